#include "blob_profile.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <mutex>

namespace fingertrack::sim {
namespace {

double normalCdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

}  // namespace

double discGaussianProfile(double radius, double sigma, double distance) {
  if (radius <= 0.0) return 0.0;
  if (sigma <= 0.0) return distance < radius ? 1.0 : 0.0;
  // Point (distance, 0); integrate over the disc row by row, b = R sin θ so that the half-width
  // w = R cos θ is smooth in θ. Rows farther than 6σ from the point contribute nothing.
  const double b_max = std::min(radius, 6.0 * sigma);
  const double theta_max = std::asin(b_max / radius);
  constexpr int kSteps = 32;  // Simpson, even
  const double h = 2.0 * theta_max / kSteps;
  const double norm = 1.0 / (std::sqrt(2.0 * 3.14159265358979323846) * sigma);
  double sum = 0.0;
  for (int i = 0; i <= kSteps; ++i) {
    const double theta = -theta_max + i * h;
    const double b = radius * std::sin(theta);
    const double w = radius * std::cos(theta);
    const double row = normalCdf((distance + w) / sigma) - normalCdf((distance - w) / sigma);
    const double f = norm * std::exp(-0.5 * b * b / (sigma * sigma)) * row * w;
    sum += f * (i == 0 || i == kSteps ? 1.0 : (i % 2 == 1 ? 4.0 : 2.0));
  }
  return std::clamp(sum * h / 3.0, 0.0, 1.0);
}

double BlobProfileTable::operator()(double radius, double distance) const {
  if (radius >= max_radius_px) return normalCdf((radius - distance) / sigma_px);
  const double rr = std::max(radius, 0.0) / radius_step_px;
  const double dd = distance / distance_step_px;
  if (dd >= columns - 1) return 0.0;
  const int r0 = static_cast<int>(rr);
  const int d0 = static_cast<int>(dd);
  const double fr = rr - r0;
  const double fd = dd - d0;
  const float* row0 = values.data() + static_cast<size_t>(r0) * static_cast<size_t>(columns);
  const float* row1 = row0 + columns;
  const double a = row0[d0] + fd * (row0[d0 + 1] - row0[d0]);
  const double b = row1[d0] + fd * (row1[d0 + 1] - row1[d0]);
  return a + fr * (b - a);
}

std::shared_ptr<const BlobProfileTable> blobProfileTable(double sigma_px) {
  static std::mutex mutex;
  static std::map<double, std::shared_ptr<const BlobProfileTable>> cache;
  std::lock_guard lock(mutex);
  auto& entry = cache[sigma_px];
  if (entry) return entry;
  auto table = std::make_shared<BlobProfileTable>();
  table->sigma_px = sigma_px;
  const int rows = static_cast<int>(std::lround(table->max_radius_px / table->radius_step_px)) + 2;
  table->columns =
      static_cast<int>(std::ceil(table->support(table->max_radius_px + table->radius_step_px) /
                                 table->distance_step_px)) + 2;
  table->values.resize(static_cast<size_t>(rows) * static_cast<size_t>(table->columns));
  for (int r = 0; r < rows; ++r) {
    const double radius = r * table->radius_step_px;
    for (int d = 0; d < table->columns; ++d) {
      const double distance = d * table->distance_step_px;
      const double v = distance > table->support(radius) + 1.0
                           ? 0.0
                           : discGaussianProfile(radius, sigma_px, distance);
      table->values[static_cast<size_t>(r) * static_cast<size_t>(table->columns) +
                    static_cast<size_t>(d)] = static_cast<float>(v);
    }
  }
  entry = std::move(table);
  return entry;
}

}  // namespace fingertrack::sim
