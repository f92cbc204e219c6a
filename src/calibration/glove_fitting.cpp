#include "fingertrack/calibration/glove_fitting.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include <Eigen/SVD>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack::calibration {

Violations GloveFitOptions::validate() const {
  Checks c;
  const Violations identification_violations = identification.validate();
  for (const auto& v : identification_violations) c.require(false, "identification." + v.key, v.value, v.rule);
  c.atLeast("min_frames", min_frames, 1).atLeast("min_pivot_frames", min_pivot_frames, 3);
  c.inRange("min_pivot_conditioning", min_pivot_conditioning, 0.0, 1.0).positive("max_pivot_rms_m", max_pivot_rms_m);
  return c.take();
}

namespace {

/// The distal frame of measured markers (conventions.md): x along p2 → p3, z the base's normal.
/// Nullopt when the finger is too straight at p1 for the normal to be defined.
std::optional<Mat3> distalRotation(const std::array<Vec3, kMaxBalls>& p) {
  const Vec3 link0 = (p[1] - p[0]).normalized(), link1 = (p[2] - p[1]).normalized();
  if (std::acos(std::clamp(link0.dot(link1), -1.0, 1.0)) < degToRad(10.0)) return std::nullopt;
  const Vec3 x = (p[3] - p[2]).normalized();
  Vec3 z = baseFrameFromMarkers(p[0], p[1], p[2]).linear().col(2);
  z = (z - z.dot(x) * x).normalized();
  Mat3 R;
  R << x, z.cross(x), z;
  return R;
}

struct Pivot {
  Vec3 offset, point;
  double conditioning = 0.0;
  double rms = 0.0;
  std::vector<double> residuals;
};

/// Least squares over the frames of p3 + R_world_distal · offset = point.
Pivot solvePivot(const std::vector<Vec3>& tips, const std::vector<Mat3>& rotations, const std::vector<bool>& use) {
  const long used = std::count(use.begin(), use.end(), true);
  Eigen::MatrixXd A(3 * used, 6);
  Eigen::VectorXd b(3 * used);
  long row = 0;
  for (size_t k = 0; k < tips.size(); ++k) {
    if (!use[k]) continue;
    A.block<3, 3>(row, 0) = rotations[k];
    A.block<3, 3>(row, 3) = -Mat3::Identity();
    b.segment<3>(row) = -tips[k];
    row += 3;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd x = svd.solve(b);
  Pivot pivot;
  pivot.offset = x.head<3>();
  pivot.point = x.tail<3>();
  pivot.conditioning = svd.singularValues()(5) / svd.singularValues()(0);
  double sum = 0;
  for (size_t k = 0; k < tips.size(); ++k) {
    pivot.residuals.push_back((tips[k] + rotations[k] * pivot.offset - pivot.point).norm());
    if (use[k]) sum += pivot.residuals.back() * pivot.residuals.back();
  }
  pivot.rms = std::sqrt(sum / static_cast<double>(std::max(used, 1L)));
  return pivot;
}

}  // namespace

GloveFit fitGlove(const Rig& rig, const GloveModel& nominal, std::span<const BlobFrame> moving,
                  std::span<const BlobFrame> pivot_frames, const GloveFitOptions& o, const std::string& source) {
  throwIfInvalid("glove fit options", o.validate());
  throwIfInvalid(source, nominal.validate(), "nominal glove ");
  const BallCapture moving_capture{gloveLayout(nominal), {moving.begin(), moving.end()}};
  const BallCapture pivot_capture{gloveLayout(nominal), {pivot_frames.begin(), pivot_frames.end()}};
  checkBallCapture(pivot_capture, source + " (pivot)");
  if (!moving.empty()) checkBallCapture(moving_capture, source);
  const std::vector<IdentifiedFrame> moved = identifyBalls(rig, moving_capture, o.identification);
  const std::vector<IdentifiedFrame> pivoted = identifyBalls(rig, pivot_capture, o.identification);

  GloveFit fit;
  fit.glove = nominal;
  fit.frames = static_cast<int>(moved.size() + pivoted.size());
  if (fit.frames < o.min_frames)
    throw InputError(source, "glove frames", std::to_string(fit.frames) + " identified",
                     "too few to measure the links (at least " + std::to_string(o.min_frames) +
                         "): keep all four balls in both views and apart from each other");
  for (size_t link = 0; link < 3; ++link) {
    double sum = 0, squares = 0;
    for (const auto* frames : {&moved, &pivoted})
      for (const IdentifiedFrame& frame : *frames) {
        const double length = (frame.point_world[link + 1] - frame.point_world[link]).norm();
        sum += length;
        squares += length * length;
      }
    const double mean = sum / fit.frames;
    fit.glove.link_lengths[link] = mean;
    fit.link_sigma_m[link] = std::sqrt(std::max(squares / fit.frames - mean * mean, 0.0) / fit.frames);
  }

  std::vector<Vec3> tips;
  std::vector<Mat3> rotations;
  for (const IdentifiedFrame& frame : pivoted)
    if (const auto R = distalRotation(frame.point_world)) {
      tips.push_back(frame.point_world[3]);
      rotations.push_back(*R);
    }
  if (static_cast<int>(tips.size()) < o.min_pivot_frames)
    throw InputError(source + " (pivot)", "pivot frames", std::to_string(tips.size()) + " usable",
                     "too few (at least " + std::to_string(o.min_pivot_frames) +
                         ", with all four balls seen and the finger bent at its middle joint)");
  std::vector<bool> use(tips.size(), true);
  Pivot pivot = solvePivot(tips, rotations, use);
  // One pass of rejection: a frame whose hot spot is far from the rest (a misidentified ball, a
  // slip of the tip) would pull the offset.
  std::vector<double> sorted = pivot.residuals;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
  const double limit = std::max(3.0 * 1.4826 * sorted[sorted.size() / 2], 5e-4);
  for (size_t k = 0; k < tips.size(); ++k) use[k] = pivot.residuals[k] <= limit;
  if (std::count(use.begin(), use.end(), true) >= o.min_pivot_frames) pivot = solvePivot(tips, rotations, use);
  if (!(pivot.conditioning >= o.min_pivot_conditioning))
    throw InputError(source + " (pivot)", "pivot conditioning", formatValue(pivot.conditioning),
                     "the finger hardly rotated about its tip (must be at least " + formatValue(o.min_pivot_conditioning) +
                         "): keep the tip on one point and tilt and turn the finger in all directions");
  if (!(pivot.rms <= o.max_pivot_rms_m))
    throw InputError(source + " (pivot)", "pivot rms_mm", formatValue(1e3 * pivot.rms),
                     "the hot spot moved (must stay within " + formatValue(1e3 * o.max_pivot_rms_m) +
                         " mm): the tip slid, or it was not held on one point");
  fit.glove.tip_offset = pivot.offset;
  fit.pivot_world = pivot.point;
  fit.pivot_rms_m = pivot.rms;
  fit.pivot_frames = static_cast<int>(std::count(use.begin(), use.end(), true));
  throwIfInvalid(source, fit.glove.validate(), "fitted glove ");
  return fit;
}

std::string formatGloveFit(const GloveFit& fit) {
  char line[320];
  const auto& L = fit.glove.link_lengths;
  const Vec3& o = fit.glove.tip_offset;
  std::snprintf(line, sizeof line,
                "links %.2f ± %.2f, %.2f ± %.2f, %.2f ± %.2f mm from %d frames; tip offset (%.2f, %.2f, %.2f) mm, "
                "pivot RMS %.2f mm over %d frames\n",
                1e3 * L[0], 1e3 * fit.link_sigma_m[0], 1e3 * L[1], 1e3 * fit.link_sigma_m[1], 1e3 * L[2],
                1e3 * fit.link_sigma_m[2], fit.frames, 1e3 * o.x(), 1e3 * o.y(), 1e3 * o.z(), 1e3 * fit.pivot_rms_m,
                fit.pivot_frames);
  return line;
}

}  // namespace fingertrack::calibration
