#include "fingertrack/calibration/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "fingertrack/calibration/coverage.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/calibration/table_frame.hpp"

namespace fingertrack::calibration {
namespace {

const cv::Scalar kCameraColour[2] = {cv::Scalar(200, 120, 40), cv::Scalar(40, 140, 230)};
const cv::Scalar kOutlierColour(40, 40, 220);
const cv::Scalar kText(30, 30, 30);
const cv::Scalar kAxis(90, 90, 90);
const cv::Scalar kBackground(255, 255, 255);

std::string format(const char* pattern, double value) {
  char text[64];
  std::snprintf(text, sizeof text, pattern, value);
  return text;
}

void label(cv::Mat& image, const std::string& text, int x, int y, double scale = 0.45) {
  cv::putText(image, text, cv::Point(x, y), cv::FONT_HERSHEY_SIMPLEX, scale, kText, 1, cv::LINE_AA);
}

double percentile(std::vector<double> values, double share) {
  if (values.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(share * static_cast<double>(values.size() - 1));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

/// A range that ends on 1, 2 or 5 times a power of ten, for readable axes.
double niceCeiling(double value) {
  if (!(value > 0.0)) return 1.0;
  const double power = std::pow(10.0, std::floor(std::log10(value)));
  for (double step : {1.0, 2.0, 5.0, 10.0})
    if (step * power >= value) return step * power;
  return 10.0 * power;
}

void writePng(const std::string& path, const cv::Mat& image) {
  bool ok = false;
  try {
    ok = cv::imwrite(path, image);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok) throw InputError(path, "", "", "cannot be written");
}

double median(std::vector<double> values) { return percentile(std::move(values), 0.5); }

std::vector<double> inlierNorms(const SelfCalibrationResult& result,
                                const std::vector<std::optional<std::array<Vec2, 2>>>& residuals,
                                CameraIndex camera) {
  std::vector<double> norms;
  for (std::size_t i = 0; i < residuals.size(); ++i)
    if (result.inlier[i] && residuals[i]) norms.push_back((*residuals[i])[static_cast<std::size_t>(camera)].norm());
  return norms;
}

cv::Mat histogramImage(const ResidualHistogram& h, const ReportOptions& options) {
  cv::Mat image(options.plot_height_px, options.plot_width_px, CV_8UC3, kBackground);
  int highest = 1;
  for (const auto& counts : h.counts)
    for (int n : counts) highest = std::max(highest, n);
  const auto bins = static_cast<int>(h.counts[0].size());
  const double bin_px = h.binWidthPx();
  for (CameraIndex c = 0; c < 2; ++c)
    for (int b = 0; b < bins; ++b) {
      const int n = h.counts[static_cast<std::size_t>(c)][static_cast<std::size_t>(b)];
      if (n == 0) continue;
      const int left = h.x0 + static_cast<int>(std::lround((b + 0.5 * c) * bin_px)) + 1;
      const int right = h.x0 + static_cast<int>(std::lround((b + 0.5 * (c + 1)) * bin_px)) - 1;
      const int top = h.y1 - std::max(1, static_cast<int>(std::lround(static_cast<double>(n) / highest * (h.y1 - h.y0))));
      cv::rectangle(image, cv::Point(left, top), cv::Point(std::max(left, right), h.y1 - 1),
                    kCameraColour[c], cv::FILLED);
    }
  cv::line(image, cv::Point(h.x0, h.y1), cv::Point(h.x1, h.y1), kAxis, 1);
  cv::line(image, cv::Point(h.x0, h.y0), cv::Point(h.x0, h.y1), kAxis, 1);
  for (int tick = 0; tick <= 5; ++tick) {
    const int x = h.x0 + (h.x1 - h.x0) * tick / 5;
    cv::line(image, cv::Point(x, h.y1), cv::Point(x, h.y1 + 5), kAxis, 1);
    label(image, format("%.3g", h.range_px * tick / 5.0), x - 12, h.y1 + 20);
  }
  label(image, "reprojection residual of the inliers, px (last bin: everything beyond)", h.x0, h.y1 + 40);
  label(image, "samples per bin (highest " + std::to_string(highest) + ")", h.x0, h.y0 - 10);
  cv::rectangle(image, cv::Point(h.x1 - 150, h.y0 + 5), cv::Point(h.x1 - 138, h.y0 + 17), kCameraColour[0], cv::FILLED);
  label(image, "camera 0", h.x1 - 132, h.y0 + 16);
  cv::rectangle(image, cv::Point(h.x1 - 150, h.y0 + 25), cv::Point(h.x1 - 138, h.y0 + 37), kCameraColour[1], cv::FILLED);
  label(image, "camera 1", h.x1 - 132, h.y0 + 36);
  return image;
}

cv::Mat coverageImage(const ReportInput& input, CameraIndex camera, const ReportOptions& options,
                      const std::vector<std::optional<std::array<Vec2, 2>>>& residuals) {
  const double scale = static_cast<double>(options.plot_width_px) / input.width_px;
  const auto height = static_cast<int>(std::lround(input.height_px * scale));
  const int title_px = 30;
  cv::Mat image(height + title_px, options.plot_width_px, CV_8UC3, kBackground);
  const auto ci = static_cast<std::size_t>(camera);
  auto at = [&](const Vec2& pixel) {
    return cv::Point2d((pixel.x() + 0.5) * scale, (pixel.y() + 0.5) * scale + title_px);
  };
  // Residual vectors are magnified so that the 95th percentile is 15 plot pixels long.
  double gain = 0.0;
  if (input.result) {
    const std::vector<double> norms = inlierNorms(*input.result, residuals, camera);
    const double p95 = percentile(norms, 0.95);
    gain = p95 > 0.0 ? niceCeiling(15.0 / (p95 * scale)) : 0.0;
  }
  const CoverageGrid grid = coverageOf(input.samples, camera, input.width_px, input.height_px, 8, 6);
  for (int row = 0; row < grid.rows(); ++row)
    for (int col = 0; col < grid.cols(); ++col) {
      const cv::Point a(col * options.plot_width_px / grid.cols(), title_px + row * height / grid.rows());
      const cv::Point b((col + 1) * options.plot_width_px / grid.cols() - 1, title_px + (row + 1) * height / grid.rows() - 1);
      if (grid.count(col, row) == 0) cv::rectangle(image, a, b, cv::Scalar(225, 225, 245), cv::FILLED);
      cv::rectangle(image, a, b, cv::Scalar(215, 215, 215), 1);
    }
  // Residual vectors first, so that every sample's dot stays visible on top of them.
  for (std::size_t i = 0; i < input.samples.size() && gain > 0.0; ++i) {
    if (!residuals[i] || !input.result->inlier[i]) continue;
    const cv::Point2d p = at(input.samples[i].pixel[ci]);
    const Vec2 r = (*residuals[i])[ci] * gain * scale;
    cv::line(image, p, p + cv::Point2d(r.x(), r.y()), cv::Scalar(60, 60, 60), 1, cv::LINE_AA);
  }
  for (std::size_t i = 0; i < input.samples.size(); ++i) {
    const cv::Point2d p = at(input.samples[i].pixel[ci]);
    if (input.result && !input.result->inlier[i])
      cv::drawMarker(image, p, kOutlierColour, cv::MARKER_TILTED_CROSS, 5, 1);
    else
      cv::circle(image, p, 1, kCameraColour[camera], cv::FILLED);
  }
  std::string title = "camera " + std::to_string(camera) + ": " + std::to_string(input.samples.size()) +
                      " samples, " + format("%.0f", 100.0 * grid.coveredFraction()) + " % of the 8 x 6 cells";
  if (gain > 0.0) title += ", residuals x " + format("%.0f", gain) + ", outliers red";
  label(image, title, 8, 20, 0.5);
  return image;
}

cv::Mat accuracyImage(const AccuracyMap& map, bool metric, const ReportOptions& options) {
  const int legend_px = 80;
  const int cell = std::max(1, options.plot_width_px / map.cols);
  cv::Mat image(cell * map.rows + legend_px, std::max(cell * map.cols, options.plot_width_px), CV_8UC3, kBackground);
  std::vector<double> valid;
  for (double s : map.sigma)
    if (std::isfinite(s)) valid.push_back(s * 1e3);  // mm, or thousandths of the baseline
  // The colours span the values found, so that the map shows where precision drops.
  const double low = valid.empty() ? 0.0 : *std::min_element(valid.begin(), valid.end());
  const double high = valid.empty() ? 1.0 : std::max(low * 1.0001 + 1e-12, *std::max_element(valid.begin(), valid.end()));
  cv::Mat grey(1, 256, CV_8UC1);
  for (int i = 0; i < 256; ++i) grey.at<std::uint8_t>(0, i) = static_cast<std::uint8_t>(i);
  cv::Mat colours;
  cv::applyColorMap(grey, colours, cv::COLORMAP_VIRIDIS);
  auto colourOf = [&](double value) {
    const int k = std::clamp(static_cast<int>((value - low) / (high - low) * 255.0), 0, 255);
    const cv::Vec3b c = colours.at<cv::Vec3b>(0, k);
    return cv::Scalar(c[0], c[1], c[2]);
  };
  for (int j = 0; j < map.rows; ++j)
    for (int i = 0; i < map.cols; ++i) {
      const double s = map.sigma[static_cast<std::size_t>(j * map.cols + i)];
      // Row 0 at the bottom, so that +v points up in the picture.
      const cv::Point a(i * cell, (map.rows - 1 - j) * cell);
      cv::rectangle(image, a, a + cv::Point(cell - 1, cell - 1),
                    std::isfinite(s) ? colourOf(s * 1e3) : cv::Scalar(200, 200, 200), cv::FILLED);
    }
  const int y = cell * map.rows;
  const std::string unit = metric ? " mm" : " / 1000 baseline";
  for (int x = 0; x < 256; ++x)
    cv::line(image, cv::Point(10 + x, y + 8), cv::Point(10 + x, y + 22), colourOf(low + (high - low) * x / 255.0), 1);
  label(image, format("%.3g", low) + unit, 10, y + 38);
  label(image, format("%.3g", high) + unit, 200, y + 38);
  label(image, "expected 3-D error (RMS) for " + format("%.2g", options.pixel_noise_px) +
                   " px centroid noise; grey: outside a view",
        290, y + 20);
  label(image, map.table_frame ? "table frame, z = " + format("%.3g", options.slice_height_m) + " m, x right, y up, " +
                                     format("%.3g", map.step * map.cols) + " m across"
                               : "plane through the samples facing the cameras, " +
                                     format("%.3g", map.step * map.cols) + (metric ? " m" : " baselines") + " across",
        10, y + 62);
  return image;
}

}  // namespace

Violations ReportOptions::validate() const {
  Checks checks;
  checks.inRange("pixel_noise_px", pixel_noise_px, 1e-4, 100.0)
      .inRange("plot_width_px", plot_width_px, 200, 4000)
      .inRange("plot_height_px", plot_height_px, 150, 4000)
      .inRange("histogram_bins", histogram_bins, 2, 1000)
      .inRange("map_cells", map_cells, 4, 1000)
      .finite("slice_height_m", slice_height_m)
      .atLeast("advise_min_samples", advise_min_samples, 0)
      .inRange("advise_min_coverage", advise_min_coverage, 0.0, 1.0)
      .positive("advise_max_blob_px", advise_max_blob_px)
      .positive("advise_max_rms_px", advise_max_rms_px)
      .inRange("advise_max_outlier_fraction", advise_max_outlier_fraction, 0.0, 1.0)
      .positive("advise_max_focal_sigma_pct", advise_max_focal_sigma_pct);
  return checks.take();
}

std::vector<std::optional<std::array<Vec2, 2>>> sampleResiduals(const SelfCalibrationResult& result,
                                                                 std::span<const PointSample> samples) {
  const Rig& rig = result.rig;
  std::vector<std::optional<std::array<Vec2, 2>>> residuals(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    std::optional<Vec3> p_world;
    if (i < result.inlier.size() && result.inlier[i]) {
      p_world = rig.camera(0).T_world_cam * result.points_cam0[i];
    } else {
      p_world = triangulateSample(rig, samples[i]);
    }
    if (!p_world) continue;
    std::array<Vec2, 2> r;
    bool ok = true;
    for (CameraIndex c = 0; c < 2 && ok; ++c) {
      const std::optional<Vec2> projected = rig.project(c, *p_world);
      ok = projected.has_value();
      if (ok) r[static_cast<std::size_t>(c)] = samples[i].pixel[static_cast<std::size_t>(c)] - *projected;
    }
    if (ok) residuals[i] = r;
  }
  return residuals;
}

int ResidualHistogram::barCentreX(int bin, CameraIndex camera) const {
  return x0 + static_cast<int>(std::lround((bin + 0.25 + 0.5 * camera) * binWidthPx()));
}

ResidualHistogram residualHistogram(const SelfCalibrationResult& result, std::span<const PointSample> samples,
                                    const ReportOptions& options) {
  const auto residuals = sampleResiduals(result, samples);
  ResidualHistogram h;
  std::array<std::vector<double>, 2> norms{inlierNorms(result, residuals, 0), inlierNorms(result, residuals, 1)};
  std::vector<double> both = norms[0];
  both.insert(both.end(), norms[1].begin(), norms[1].end());
  h.range_px = niceCeiling(std::max(1e-6, 1.1 * percentile(both, 0.995)));
  h.x0 = 60;
  h.x1 = options.plot_width_px - 20;
  h.y0 = 40;
  h.y1 = options.plot_height_px - 50;
  for (std::size_t c = 0; c < 2; ++c) {
    h.counts[c].assign(static_cast<std::size_t>(options.histogram_bins), 0);
    for (double n : norms[c]) {
      const auto bin = std::min(options.histogram_bins - 1, static_cast<int>(n / h.range_px * options.histogram_bins));
      ++h.counts[c][static_cast<std::size_t>(bin)];
    }
  }
  return h;
}

AccuracyMap accuracyMap(const SelfCalibrationResult& result, std::span<const PointSample> samples,
                        const ReportOptions& options) {
  const Rig& rig = result.rig;
  AccuracyMap map;
  map.table_frame = !rig.camera(0).T_world_cam.isApprox(Pose3::Identity(), 1e-12);
  std::vector<Vec3> points;
  for (std::size_t i = 0; i < samples.size() && i < result.inlier.size(); ++i)
    if (result.inlier[i]) points.push_back(rig.camera(0).T_world_cam * result.points_cam0[i]);
  Vec3 centroid = Vec3::Zero();
  for (const Vec3& p : points) centroid += p;
  if (!points.empty()) centroid /= static_cast<double>(points.size());
  if (map.table_frame) {
    map.u = Vec3::UnitX();
    map.v = Vec3::UnitY();
    centroid.z() = options.slice_height_m;
  } else {
    // Facing the cameras: the normal is the mean direction from the point to the cameras.
    Vec3 normal = Vec3::Zero();
    for (CameraIndex c = 0; c < rig.cameraCount(); ++c)
      normal += (rig.camera(c).T_world_cam.translation() - centroid).normalized();
    normal.normalize();
    const Vec3 x_cam0 = rig.camera(0).T_world_cam.linear().col(0);
    map.u = (x_cam0 - x_cam0.dot(normal) * normal).normalized();
    // v = normal × u points away from camera 0's image y (image down), so up is up.
    map.v = normal.cross(map.u);
  }
  double half_u = 0.0, half_v = 0.0;
  for (const Vec3& p : points) {
    half_u = std::max(half_u, std::abs((p - centroid).dot(map.u)));
    half_v = std::max(half_v, std::abs((p - centroid).dot(map.v)));
  }
  const double baseline = rig.relativePose(0, 1).translation().norm();
  const double half = 1.2 * std::max({half_u, half_v, 0.25 * baseline});
  map.cols = options.map_cells;
  map.rows = std::max(4, static_cast<int>(std::lround(options.map_cells * std::min(1.0, std::max(half_v, 1e-9) / std::max(half_u, 1e-9)))));
  map.rows = std::min(map.rows, options.map_cells);
  map.step = 2.0 * half / map.cols;
  map.origin = centroid - half * map.u - 0.5 * map.rows * map.step * map.v;
  map.sigma.assign(static_cast<std::size_t>(map.cols * map.rows), std::nan(""));
  const double variance = options.pixel_noise_px * options.pixel_noise_px;
  for (int j = 0; j < map.rows; ++j)
    for (int i = 0; i < map.cols; ++i) {
      const Vec3 p = map.origin + (i + 0.5) * map.step * map.u + (j + 0.5) * map.step * map.v;
      Mat3 information = Mat3::Zero();
      bool seen = true;
      for (CameraIndex c = 0; c < 2 && seen; ++c) {
        Mat23 J;
        const std::optional<Vec2> pixel = rig.project(c, p, &J);
        seen = pixel && rig.camera(c).model.inImage(*pixel);
        if (seen) information += J.transpose() * J / variance;
      }
      if (!seen) continue;
      const Eigen::LDLT<Mat3> ldlt(information);
      if (ldlt.info() != Eigen::Success) continue;
      const double trace = ldlt.solve(Mat3::Identity()).trace();
      if (trace > 0.0 && std::isfinite(trace)) map.sigma[static_cast<std::size_t>(j * map.cols + i)] = std::sqrt(trace);
    }
  return map;
}

std::vector<std::string> calibrationAdvice(const ReportInput& input, const ReportOptions& options) {
  std::vector<std::string> advice;
  const SelfCalibrationResult* result = input.result;
  const int usable = result ? result->inliers : static_cast<int>(input.samples.size());
  if (usable < options.advise_min_samples)
    advice.push_back("Too few samples (" + std::to_string(usable) + " usable, " +
                     std::to_string(options.advise_min_samples) +
                     " wanted): wave the marker longer, or raise --samples.");
  for (CameraIndex c = 0; c < 2; ++c) {
    const CoverageGrid grid = coverageOf(input.samples, c, input.width_px, input.height_px, 8, 6);
    if (grid.coveredFraction() < options.advise_min_coverage)
      advice.push_back("Camera " + std::to_string(c) + " saw the marker in only " +
                       format("%.0f", 100.0 * grid.coveredFraction()) +
                       " % of its image: wave it into the corners and along the edges of both views, near "
                       "and far (distortion and focal length are measured there).");
  }
  if (!input.blobs.empty()) {
    for (CameraIndex c = 0; c < 2; ++c) {
      std::vector<double> sizes;
      for (const SampleBlobs& b : input.blobs) sizes.push_back(b.major_axis_px[static_cast<std::size_t>(c)]);
      const double size = median(sizes);
      if (size > options.advise_max_blob_px)
        advice.push_back("Camera " + std::to_string(c) + "'s blobs are " + format("%.0f", size) +
                         " px across (median): focus its lens on the workspace, or keep the marker farther "
                         "away (large blobs give poor centroids).");
    }
  }
  if (result) {
    for (CameraIndex c = 0; c < 2; ++c) {
      const CameraReport& camera = result->cameras[static_cast<std::size_t>(c)];
      if (camera.rms_px > options.advise_max_rms_px)
        advice.push_back("Camera " + std::to_string(c) + "'s reprojection RMS is " + format("%.2f", camera.rms_px) +
                         " px: check that the cameras are synchronised and nothing moved during the capture, "
                         "then recalibrate.");
      if (camera.focal_sigma_pct > options.advise_max_focal_sigma_pct)
        advice.push_back("Camera " + std::to_string(c) + "'s focal length is uncertain by " +
                         format("%.2f", camera.focal_sigma_pct) +
                         " %: cover more depth and the image borders, or add a glove or wand capture.");
    }
    const double outlier_share = result->samples > 0 ? static_cast<double>(result->outliers) / result->samples : 0.0;
    if (outlier_share > options.advise_max_outlier_fraction)
      advice.push_back(format("%.0f", 100.0 * outlier_share) +
                       " % of the samples were outliers: cover or remove other reflections, and keep a "
                       "single marker in view.");
    if (!result->metric)
      advice.push_back("No metric scale: measure the distance between the camera centres and give it with "
                       "--baseline-m.");
  } else if (!input.refusal.empty()) {
    advice.push_back("The solver refused the capture (" + input.refusal +
                     "): follow the advice above and capture again.");
  }
  return advice;
}

std::string reportText(const ReportInput& input, const ReportOptions& options) {
  std::string text;
  if (input.result) {
    text += formatReport(*input.result);
    if (text.empty() || text.back() != '\n') text += '\n';
  } else {
    text += "calibration refused: " + input.refusal + "\n";
  }
  char line[256];
  if (input.counts) {
    const CaptureCounts& n = *input.counts;
    std::snprintf(line, sizeof line,
                  "capture: %lld frame sets, %lld kept, %lld skipped without a blob in a camera, %lld with "
                  "several, %lld learning the static mask, %lld blobs masked\n",
                  static_cast<long long>(n.sets), static_cast<long long>(n.kept), static_cast<long long>(n.no_blob),
                  static_cast<long long>(n.several_blobs), static_cast<long long>(n.learning),
                  static_cast<long long>(n.masked_blobs));
    text += line;
  }
  for (CameraIndex c = 0; c < 2; ++c) {
    const CoverageGrid grid = coverageOf(input.samples, c, input.width_px, input.height_px, 8, 6);
    std::snprintf(line, sizeof line, "camera %d coverage: %.0f %% of 8 x 6 cells", c, 100.0 * grid.coveredFraction());
    text += line;
    if (!input.blobs.empty()) {
      std::vector<double> sizes;
      for (const SampleBlobs& b : input.blobs) sizes.push_back(b.major_axis_px[static_cast<std::size_t>(c)]);
      std::snprintf(line, sizeof line, ", median blob %.1f px", median(sizes));
      text += line;
    }
    text += '\n';
  }
  const std::vector<std::string> advice = calibrationAdvice(input, options);
  if (advice.empty()) {
    text += "advice: none, the capture looks good\n";
  } else {
    text += "advice:\n";
    for (const std::string& a : advice) text += "  - " + a + "\n";
  }
  return text;
}

void writeReport(const std::string& directory, const ReportInput& input, const ReportOptions& options) {
  throwIfInvalid("ReportOptions", options.validate());
  std::error_code error;
  std::filesystem::create_directories(directory, error);
  if (!std::filesystem::is_directory(directory))
    throw InputError("--report", "directory", directory, "cannot be created");
  const std::string text = reportText(input, options);
  {
    std::ofstream file(directory + "/report.txt");
    file << text;
    if (!file) throw InputError(directory + "/report.txt", "", "", "cannot be written");
  }
  std::vector<std::optional<std::array<Vec2, 2>>> residuals;
  if (input.result) residuals = sampleResiduals(*input.result, input.samples);
  for (CameraIndex c = 0; c < 2; ++c)
    writePng(directory + "/coverage_cam" + std::to_string(c) + ".png", coverageImage(input, c, options, residuals));
  if (!input.result) return;
  writePng(directory + "/residual_histogram.png",
           histogramImage(residualHistogram(*input.result, input.samples, options), options));
  writePng(directory + "/accuracy_map.png",
           accuracyImage(accuracyMap(*input.result, input.samples, options), input.result->metric, options));
}

}  // namespace fingertrack::calibration
