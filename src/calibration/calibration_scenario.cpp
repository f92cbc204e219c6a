#include "fingertrack/calibration/calibration_scenario.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <vector>

#include <Eigen/Geometry>
#include <Eigen/LU>

#include "fingertrack/stereo/epipolar.hpp"

namespace fingertrack::calibration {
namespace {

std::optional<Vec3> triangulatePixels(const Rig& rig, const std::array<Vec2, 2>& pixels, double* rms_px) {
  std::array<TriangulationInput, 2> observations;
  std::vector<ImagePoint> points;
  for (CameraIndex c = 0; c < 2; ++c) {
    undistortPoints(rig.camera(c).model, std::span(&pixels[static_cast<size_t>(c)], 1), points);
    observations[static_cast<size_t>(c)] = {c, points[0]};
  }
  return triangulate(rig, observations, rms_px);
}

Rig withBaseline(Rig rig, double baseline_m) {
  Pose3 T_cam1_cam0 = rig.relativePose(0, 1);
  T_cam1_cam0.translation() *= baseline_m / T_cam1_cam0.translation().norm();
  rig.camera(1).T_world_cam = rig.camera(0).T_world_cam * T_cam1_cam0.inverse();
  return rig;
}

double threadCpuSeconds() {
  timespec now{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &now);
  return static_cast<double>(now.tv_sec) + 1e-9 * static_cast<double>(now.tv_nsec);
}

struct TriangulationErrors {
  /// In camera 0's frame as the calibration defines it.
  double unaligned_m = 0.0;
  /// After the best rigid motion (no scale) onto the truth: the table-frame step sets the frame
  /// in use, so what matters for tracking is the shape, and the scale.
  double aligned_m = 0.0;
};

/// RMS 3-D errors of the held-out points triangulated with `rig`, whose world frame is the
/// truth's camera 0 (T_rig_world).
TriangulationErrors triangulationErrors(const Rig& rig, const Pose3& T_rig_world, const SimulatedWave& held_out) {
  std::vector<Vec3> solved, truth;
  for (size_t i = 0; i < held_out.samples.size(); ++i)
    if (const auto p = triangulatePixels(rig, held_out.samples[i].pixel, nullptr)) {
      solved.push_back(*p);
      truth.push_back(T_rig_world * held_out.p_world[i]);
    }
  const auto n = static_cast<Eigen::Index>(solved.size());
  Eigen::Matrix3Xd from(3, n), to(3, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    from.col(i) = solved[static_cast<size_t>(i)];
    to.col(i) = truth[static_cast<size_t>(i)];
  }
  const Eigen::Matrix4d alignment = Eigen::umeyama(from, to, false);
  const Eigen::Matrix3Xd aligned = (alignment.topLeftCorner<3, 3>() * from).colwise() + alignment.topRightCorner<3, 1>();
  const double count = static_cast<double>(std::max<Eigen::Index>(n, 1));
  return {std::sqrt((from - to).squaredNorm() / count), std::sqrt((aligned - to).squaredNorm() / count)};
}

}  // namespace

CalibrationMetrics runCalibrationScenario(const CalibrationScenario& s) {
  const Rig truth = sim::makeRig(s.rig);
  const SimulatedWave wave = simulateWave(truth, s.wave);
  std::vector<BallCapture> captures;
  if (s.glove) captures.push_back(simulateGloveCapture(truth, s.glove_model, s.glove_capture).capture);
  if (s.wand) captures.push_back(simulateWandCapture(truth, s.wand_length_m, s.wand_capture).capture);
  const Pose3 T_true = truth.relativePose(0, 1);
  const double true_baseline = T_true.translation().norm();
  SelfCalibrationOptions options;
  options.width_px = truth.camera(0).model.width();
  options.height_px = truth.camera(0).model.height();
  options.baseline_m = true_baseline + s.tape_error_m;
  if (s.focal_guess_factor > 0) options.focal_guess_px = s.focal_guess_factor * truth.camera(0).model.intrinsics().fx_px;

  CalibrationMetrics m;
  const auto start = std::chrono::steady_clock::now();
  const double cpu_start = threadCpuSeconds();
  m.result = selfCalibrate(wave.samples, options, s.name, captures);
  m.cpu_seconds = threadCpuSeconds() - cpu_start;
  m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const SelfCalibrationResult& r = m.result;

  m.samples = r.samples;
  m.outliers = r.outliers;
  m.true_outliers = static_cast<int>(std::count(wave.outlier.begin(), wave.outlier.end(), true));
  for (const BallCaptureReport& b : r.ball_captures) m.ball_frames_used += b.frames_used;
  double true_sum = 0;
  for (size_t i = 0; i < wave.samples.size(); ++i) {
    if (!r.inlier[i]) continue;
    double rms = 0;
    if (triangulatePixels(truth, wave.samples[i].pixel, &rms)) true_sum += rms * rms;
  }
  m.true_reprojection_rmse_px = std::sqrt(true_sum / std::max(r.inliers, 1));
  m.reprojection_rmse_px = std::sqrt(0.5 * (r.cameras[0].rms_px * r.cameras[0].rms_px + r.cameras[1].rms_px * r.cameras[1].rms_px));
  m.reprojection_ratio = m.reprojection_rmse_px / m.true_reprojection_rmse_px;
  for (CameraIndex c = 0; c < 2; ++c) {
    const auto& t = truth.camera(c).model.intrinsics();
    const auto& e = r.rig.camera(c).model.intrinsics();
    m.focal_error_pct = std::max(m.focal_error_pct, 100.0 * std::abs(e.fx_px - t.fx_px) / t.fx_px);
    m.focal_sigma_pct = std::max(m.focal_sigma_pct, r.cameras[static_cast<size_t>(c)].focal_sigma_pct);
    m.principal_error_px = std::max(m.principal_error_px, Vec2(e.cx_px - t.cx_px, e.cy_px - t.cy_px).norm());
  }
  const Pose3 T_solved = r.rig.relativePose(0, 1);
  m.rotation_error_deg = radToDeg(Eigen::AngleAxisd(T_true.linear().transpose() * T_solved.linear()).angle());
  const double cosine = T_true.translation().normalized().dot(T_solved.translation().normalized());
  m.translation_direction_error_deg = radToDeg(std::acos(std::min(1.0, cosine)));
  m.baseline_error_pct_tape = 100.0 * std::abs(T_solved.translation().norm() - true_baseline) / true_baseline;
  m.baseline_error_pct_distances = r.distance_baseline_m > 0
                                       ? 100.0 * std::abs(r.distance_baseline_m - true_baseline) / true_baseline
                                       : 0.0;

  const SimulatedWave held_out = simulateWave(truth, s.held_out);
  const Pose3 T_cam0_world = truth.camera(0).T_world_cam.inverse();
  const TriangulationErrors true_errors = triangulationErrors(truth, Pose3::Identity(), held_out);
  const TriangulationErrors tape = triangulationErrors(r.rig, T_cam0_world, held_out);
  const TriangulationErrors distances =
      r.distance_baseline_m > 0 ? triangulationErrors(withBaseline(r.rig, r.distance_baseline_m), T_cam0_world, held_out) : tape;
  m.true_triangulation_rmse_m = true_errors.aligned_m;
  m.triangulation_rmse_m = distances.aligned_m;
  m.triangulation_ratio = distances.aligned_m / true_errors.aligned_m;
  m.triangulation_ratio_tape = tape.aligned_m / true_errors.aligned_m;
  m.triangulation_ratio_unaligned = distances.unaligned_m / true_errors.unaligned_m;
  return m;
}

}  // namespace fingertrack::calibration
