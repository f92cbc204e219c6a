#include "fingertrack/calibration/self_calibration.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <optional>

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <opencv2/calib3d.hpp>
#include <Eigen/Geometry>

#include "fingertrack/calibration/projection.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/stereo/epipolar.hpp"

namespace fingertrack::calibration {
namespace {

// Parameter blocks of one camera, kept apart so that the covariance can be asked per block.
struct CameraParameters {
  double focal_px = 0.0;
  double principal_px[2] = {0.0, 0.0};
  double radial[2] = {0.0, 0.0};
};

/// An identified frame of a ball capture: its balls' points in one parameter block, so that the
/// distance residuals between them keep the points of different frames independent (Schur).
struct BallFrameState {
  int capture = 0;
  int frame = 0;
  std::array<std::array<Vec2, 2>, kMaxBalls> pixel{};
  std::array<double, 3 * kMaxBalls> points{};
};

struct State {
  std::array<CameraParameters, 2> cameras;
  /// x_cam1 = R(angle_axis) · x_cam0 + translation, |translation| = 1.
  double angle_axis[3] = {0.0, 0.0, 0.0};
  double translation[3] = {1.0, 0.0, 0.0};
  std::vector<Vec3> points_cam0;
  std::vector<BallFrameState> ball_frames;
  /// Metres per unit of the solution (= the baseline) as the known distances fix it.
  double scale = 1.0;
};

/// `offset` picks one ball's point out of a ball frame's block.
struct Camera0Residual {
  Vec2 observed;
  int offset = 0;
  template <typename T>
  bool operator()(const T* focal, const T* principal, const T* radial, const T* point, T* residual) const {
    T pixel[2];
    projectRadial(focal[0], principal, radial, point + offset, pixel);
    residual[0] = pixel[0] - T(observed.x());
    residual[1] = pixel[1] - T(observed.y());
    return true;
  }
};

struct Camera1Residual {
  Vec2 observed;
  int offset = 0;
  template <typename T>
  bool operator()(const T* focal, const T* principal, const T* radial, const T* angle_axis,
                  const T* translation, const T* point, T* residual) const {
    T p_cam1[3];
    ceres::AngleAxisRotatePoint(angle_axis, point + offset, p_cam1);
    for (int i = 0; i < 3; ++i) p_cam1[i] += translation[i];
    T pixel[2];
    projectRadial(focal[0], principal, radial, p_cam1, pixel);
    residual[0] = pixel[0] - T(observed.x());
    residual[1] = pixel[1] - T(observed.y());
    return true;
  }
};

/// (scale · |X_a − X_b| − L) in units of the distance sigma, times the pixel noise so that it keeps
/// its strength against the unit-weight pixel residuals.
struct KnownDistanceResidual {
  int offset_a = 0;
  int offset_b = 3;
  double length_m = 0.0;
  double weight = 1.0;
  template <typename T>
  bool operator()(const T* scale, const T* points, T* residual) const {
    T squared = T(0.0);
    for (int i = 0; i < 3; ++i) {
      const T d = points[offset_a + i] - points[offset_b + i];
      squared += d * d;
    }
    residual[0] = (scale[0] * ceres::sqrt(squared) - T(length_m)) * T(weight);
    return true;
  }
};

struct PrincipalPointPrior {
  Vec2 centre;
  double sigma_px;
  template <typename T>
  bool operator()(const T* principal, T* residual) const {
    residual[0] = (principal[0] - T(centre.x())) / T(sigma_px);
    residual[1] = (principal[1] - T(centre.y())) / T(sigma_px);
    return true;
  }
};

Vec2 imageCentre(const SelfCalibrationOptions& o) {
  return {0.5 * (o.width_px - 1), 0.5 * (o.height_px - 1)};
}

Pose3 cam1FromCam0(const State& s) {
  Pose3 T_cam1_cam0 = Pose3::Identity();
  const Vec3 aa(s.angle_axis[0], s.angle_axis[1], s.angle_axis[2]);
  if (aa.norm() > 0) T_cam1_cam0.linear() = Eigen::AngleAxisd(aa.norm(), aa.normalized()).toRotationMatrix();
  T_cam1_cam0.translation() = Vec3(s.translation[0], s.translation[1], s.translation[2]);
  return T_cam1_cam0;
}

Rig rigOf(const State& s, const SelfCalibrationOptions& o, double scale) {
  std::vector<RigCamera> cameras(2);
  for (size_t i = 0; i < 2; ++i) {
    const CameraParameters& p = s.cameras[i];
    CameraIntrinsics in;
    in.width_px = o.width_px;
    in.height_px = o.height_px;
    in.fx_px = in.fy_px = p.focal_px;
    in.cx_px = p.principal_px[0];
    in.cy_px = p.principal_px[1];
    in.distortion = {p.radial[0], p.radial[1], 0.0, 0.0, 0.0};
    cameras[i].model = CameraModel(in);
  }
  Pose3 T_cam1_cam0 = cam1FromCam0(s);
  T_cam1_cam0.translation() *= scale;
  cameras[1].T_world_cam = T_cam1_cam0.inverse();
  return Rig(std::move(cameras));
}

/// Initial relative pose from the essential matrix on nominal, undistorted intrinsics; marks the
/// RANSAC inliers.
State initialEstimate(std::span<const PointSample> samples, const SelfCalibrationOptions& o,
                      std::vector<bool>& inlier, const std::string& source) {
  const double focal = o.focal_guess_px > 0 ? o.focal_guess_px : static_cast<double>(o.width_px);
  const Vec2 centre = imageCentre(o);
  std::vector<cv::Point2d> points0, points1;
  for (const PointSample& s : samples) {
    points0.emplace_back(s.pixel[0].x(), s.pixel[0].y());
    points1.emplace_back(s.pixel[1].x(), s.pixel[1].y());
  }
  const cv::Matx33d K(focal, 0, centre.x(), 0, focal, centre.y(), 0, 0, 1);
  cv::Mat mask;
  cv::Mat E = cv::findEssentialMat(points0, points1, K, cv::RANSAC, 0.9999, o.ransac_threshold_px, mask);
  if (E.rows < 3) throw InputError(source, "samples", std::to_string(samples.size()), "no essential matrix fits the samples (degenerate capture)");
  E = E.rowRange(0, 3).clone();
  cv::Mat R, t;
  const int in_front = cv::recoverPose(E, points0, points1, K, R, t, mask);
  if (in_front < o.min_samples)
    throw InputError(source, "samples", std::to_string(in_front) + " consistent",
                     "an essential matrix needs at least " + std::to_string(o.min_samples) + " samples in front of both cameras");
  State state;
  for (auto& camera : state.cameras) {
    camera.focal_px = focal;
    camera.principal_px[0] = centre.x();
    camera.principal_px[1] = centre.y();
  }
  double rotation[9];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) rotation[c * 3 + r] = R.at<double>(r, c);  // column-major
  ceres::RotationMatrixToAngleAxis(rotation, state.angle_axis);
  const Vec3 direction = Vec3(t.at<double>(0), t.at<double>(1), t.at<double>(2)).normalized();
  for (int i = 0; i < 3; ++i) state.translation[i] = direction[i];
  inlier.assign(samples.size(), false);
  for (size_t i = 0; i < samples.size(); ++i) inlier[i] = mask.at<unsigned char>(static_cast<int>(i)) != 0;
  state.points_cam0.assign(samples.size(), Vec3::Zero());
  return state;
}

/// Triangulates every sample through the full camera model of `state` and marks as outliers
/// those that fail or whose reprojection RMS exceeds the threshold. Returns the threshold.
double triangulateAndClassify(std::span<const PointSample> samples, const SelfCalibrationOptions& o,
                              State& state, std::vector<bool>& inlier) {
  const Rig rig = rigOf(state, o, 1.0);
  std::vector<double> rms(samples.size(), std::numeric_limits<double>::infinity());
  std::vector<ImagePoint> image_points;
  for (size_t i = 0; i < samples.size(); ++i) {
    std::array<TriangulationInput, 2> observations;
    for (CameraIndex camera = 0; camera < 2; ++camera) {
      undistortPoints(rig.camera(camera).model, std::span(&samples[i].pixel[static_cast<size_t>(camera)], 1), image_points);
      observations[static_cast<size_t>(camera)] = {camera, image_points[0]};
    }
    double sample_rms = 0.0;
    if (const auto p = triangulate(rig, observations, &sample_rms)) {
      state.points_cam0[i] = *p;
      rms[i] = sample_rms;
    }
  }
  std::vector<double> finite;
  for (size_t i = 0; i < rms.size(); ++i)
    if (inlier[i] && std::isfinite(rms[i])) finite.push_back(rms[i]);
  double threshold = o.outlier_threshold_px;
  if (!finite.empty()) {
    std::nth_element(finite.begin(), finite.begin() + static_cast<long>(finite.size() / 2), finite.end());
    threshold = std::max(threshold, 5.0 * 1.4826 * finite[finite.size() / 2]);
  }
  for (size_t i = 0; i < samples.size(); ++i) inlier[i] = rms[i] <= threshold;
  return threshold;
}

struct BundleOutcome {
  int iterations = 0;
  std::array<double, 2> rms_px{0, 0};
  /// Residual variance per pixel coordinate (unit-weight variance of the fit).
  double variance_px2 = 0.0;
  std::array<double, 2> focal_sigma_px{0, 0};
  std::array<Vec2, 2> principal_sigma_px{Vec2::Zero(), Vec2::Zero()};
  std::array<Vec2, 2> radial_sigma{Vec2::Zero(), Vec2::Zero()};
  double rotation_sigma_rad = 0.0;
  double translation_direction_sigma_rad = 0.0;
  double scale_sigma = 0.0;
  bool covariance_ok = false;
};

/// Weight of a known-distance residual: see KnownDistanceResidual.
double distanceWeight(const SelfCalibrationOptions& o, double noise_px) { return noise_px / o.known_distance_sigma_m; }

/// `noise_px` is the pixel noise sigma estimated so far: the pixel residuals carry unit weight,
/// so the prior and the known distances are scaled by it to keep their intended strength.
/// `max_iterations` 0 evaluates the problem as it stands (for the covariance of a solution).
BundleOutcome bundleAdjust(std::span<const PointSample> samples, std::span<const BallCapture> captures,
                           const SelfCalibrationOptions& o, const std::vector<bool>& inlier, double noise_px,
                           State& state, int max_iterations, bool with_covariance) {
  ceres::Problem problem;
  const auto loss = [&] { return new ceres::HuberLoss(o.robust_loss_px); };
  CameraParameters& c0 = state.cameras[0];
  CameraParameters& c1 = state.cameras[1];
  for (size_t i = 0; i < samples.size(); ++i) {
    if (!inlier[i]) continue;
    double* point = state.points_cam0[i].data();
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<Camera0Residual, 2, 1, 2, 2, 3>(new Camera0Residual{samples[i].pixel[0]}),
        loss(), &c0.focal_px, c0.principal_px, c0.radial, point);
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<Camera1Residual, 2, 1, 2, 2, 3, 3, 3>(new Camera1Residual{samples[i].pixel[1]}),
        loss(), &c1.focal_px, c1.principal_px, c1.radial, state.angle_axis, state.translation, point);
  }
  int ball_points = 0, distance_residuals = 0;
  for (BallFrameState& frame : state.ball_frames) {
    const BallLayout& layout = captures[static_cast<size_t>(frame.capture)].layout;
    double* points = frame.points.data();
    for (int ball = 0; ball < layout.balls; ++ball) {
      const auto& pixel = frame.pixel[static_cast<size_t>(ball)];
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Camera0Residual, 2, 1, 2, 2, 3 * kMaxBalls>(
                                   new Camera0Residual{pixel[0], 3 * ball}),
                               loss(), &c0.focal_px, c0.principal_px, c0.radial, points);
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Camera1Residual, 2, 1, 2, 2, 3, 3, 3 * kMaxBalls>(
                                   new Camera1Residual{pixel[1], 3 * ball}),
                               loss(), &c1.focal_px, c1.principal_px, c1.radial, state.angle_axis,
                               state.translation, points);
    }
    for (const KnownDistance& d : layout.distances) {
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<KnownDistanceResidual, 1, 1, 3 * kMaxBalls>(
                                   new KnownDistanceResidual{3 * d.ball_a, 3 * d.ball_b, d.length_m, distanceWeight(o, noise_px)}),
                               nullptr, &state.scale, points);
      ++distance_residuals;
    }
    ball_points += layout.balls;
    if (layout.balls < kMaxBalls) {
      std::vector<int> unused;
      for (int i = 3 * layout.balls; i < 3 * kMaxBalls; ++i) unused.push_back(i);
      problem.SetManifold(points, new ceres::SubsetManifold(3 * kMaxBalls, unused));
    }
  }
  const Vec2 centre = imageCentre(o);
  for (CameraParameters& c : state.cameras) {
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PrincipalPointPrior, 2, 2>(
                                 new PrincipalPointPrior{centre, o.principal_point_sigma_px / noise_px}),
                             nullptr, c.principal_px);
    if (!o.solve_k2) problem.SetManifold(c.radial, new ceres::SubsetManifold(2, {1}));
  }
  problem.SetManifold(state.translation, new ceres::SphereManifold<3>());

  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  solver_options.max_num_iterations = max_iterations;
  // The focal lengths lie in a flat valley of the cost: default tolerances stop early, near
  // the start.
  solver_options.function_tolerance = 1e-15;
  solver_options.parameter_tolerance = 1e-14;
  solver_options.gradient_tolerance = 1e-16;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  BundleOutcome outcome;
  if (max_iterations > 0) {
    ceres::Solver::Summary summary;
    ceres::Solve(solver_options, &problem, &summary);
    outcome.iterations = static_cast<int>(summary.iterations.size());
  }
  std::array<double, 2> sum_squares{0, 0};
  int count = 0;
  const Pose3 T_cam1_cam0 = cam1FromCam0(state);
  const auto add = [&](const Vec3& p_cam0, const std::array<Vec2, 2>& observed) {
    const Vec3 p_cam[2] = {p_cam0, T_cam1_cam0 * p_cam0};
    for (size_t camera = 0; camera < 2; ++camera) {
      const CameraParameters& c = state.cameras[camera];
      Vec2 pixel;
      projectRadial(c.focal_px, c.principal_px, c.radial, p_cam[camera].data(), pixel.data());
      sum_squares[camera] += (pixel - observed[camera]).squaredNorm();
    }
  };
  for (size_t i = 0; i < samples.size(); ++i) {
    if (!inlier[i]) continue;
    ++count;
    add(state.points_cam0[i], samples[i].pixel);
  }
  // The reported RMS is the wave's; the ball frames count for the residual variance.
  for (size_t camera = 0; camera < 2; ++camera) outcome.rms_px[camera] = std::sqrt(sum_squares[camera] / std::max(count, 1));
  double distance_squares = 0.0;
  for (const BallFrameState& frame : state.ball_frames) {
    const BallLayout& layout = captures[static_cast<size_t>(frame.capture)].layout;
    for (int ball = 0; ball < layout.balls; ++ball)
      add(Vec3(frame.points[static_cast<size_t>(3 * ball)], frame.points[static_cast<size_t>(3 * ball + 1)],
               frame.points[static_cast<size_t>(3 * ball + 2)]),
          frame.pixel[static_cast<size_t>(ball)]);
    for (const KnownDistance& d : layout.distances) {
      double residual = 0.0;
      KnownDistanceResidual{3 * d.ball_a, 3 * d.ball_b, d.length_m, distanceWeight(o, noise_px)}(&state.scale, frame.points.data(), &residual);
      distance_squares += residual * residual;
    }
  }
  const int parameters = 3 * (count + ball_points) + 2 * (o.solve_k2 ? 5 : 4) + 5 + (state.ball_frames.empty() ? 0 : 1);
  const int residuals = 4 * (count + ball_points) + distance_residuals;
  outcome.variance_px2 = (sum_squares[0] + sum_squares[1] + distance_squares) / std::max(residuals - parameters, 1);
  if (!with_covariance) return outcome;

  ceres::Covariance::Options covariance_options;
  covariance_options.algorithm_type = ceres::SPARSE_QR;
  covariance_options.num_threads = 1;
  ceres::Covariance covariance(covariance_options);
  std::vector<const double*> parameter_blocks;
  for (const CameraParameters& c : state.cameras) {
    parameter_blocks.push_back(&c.focal_px);
    parameter_blocks.push_back(c.principal_px);
    parameter_blocks.push_back(c.radial);
  }
  parameter_blocks.push_back(state.angle_axis);
  parameter_blocks.push_back(state.translation);
  if (!state.ball_frames.empty()) parameter_blocks.push_back(&state.scale);
  std::vector<std::pair<const double*, const double*>> blocks;
  for (const double* block : parameter_blocks) blocks.emplace_back(block, block);
  outcome.covariance_ok = covariance.Compute(blocks, &problem);
  if (!outcome.covariance_ok) return outcome;
  const double v = outcome.variance_px2;
  for (size_t camera = 0; camera < 2; ++camera) {
    const CameraParameters& c = state.cameras[camera];
    double focal_variance = 0.0, principal[4], radial[4];
    covariance.GetCovarianceBlock(&c.focal_px, &c.focal_px, &focal_variance);
    covariance.GetCovarianceBlock(c.principal_px, c.principal_px, principal);
    covariance.GetCovarianceBlock(c.radial, c.radial, radial);
    outcome.focal_sigma_px[camera] = std::sqrt(focal_variance * v);
    outcome.principal_sigma_px[camera] = Vec2(std::sqrt(principal[0] * v), std::sqrt(principal[3] * v));
    outcome.radial_sigma[camera] = Vec2(std::sqrt(radial[0] * v), std::sqrt(radial[3] * v));
  }
  double rotation[9], translation[9];
  covariance.GetCovarianceBlock(state.angle_axis, state.angle_axis, rotation);
  covariance.GetCovarianceBlock(state.translation, state.translation, translation);
  outcome.rotation_sigma_rad = std::sqrt((rotation[0] + rotation[4] + rotation[8]) * v / 3.0);
  // The unit translation's ambient covariance: its trace is the variance of the direction's angle.
  outcome.translation_direction_sigma_rad = std::sqrt((translation[0] + translation[4] + translation[8]) * v);
  if (!state.ball_frames.empty()) {
    double scale_variance = 0.0;
    covariance.GetCovarianceBlock(&state.scale, &state.scale, &scale_variance);
    outcome.scale_sigma = std::sqrt(scale_variance * v);
  }
  return outcome;
}

int countTrue(const std::vector<bool>& flags) { return static_cast<int>(std::count(flags.begin(), flags.end(), true)); }

/// Refuses samples that cannot determine a calibration before any solving: a marker that stays
/// at one place in an image (a camera that sees nothing but a reflection) or moves along a line.
void checkSpread(std::span<const PointSample> samples, const SelfCalibrationOptions& o, const std::string& source) {
  const double minimum_px = 0.02 * std::min(o.width_px, o.height_px);
  for (size_t camera = 0; camera < 2; ++camera) {
    Vec2 mean = Vec2::Zero();
    for (const PointSample& s : samples) mean += s.pixel[camera];
    mean /= static_cast<double>(samples.size());
    Mat2 scatter = Mat2::Zero();
    for (const PointSample& s : samples) scatter += (s.pixel[camera] - mean) * (s.pixel[camera] - mean).transpose();
    scatter /= static_cast<double>(samples.size());
    const Eigen::SelfAdjointEigenSolver<Mat2> eigen(scatter);
    const double largest = std::sqrt(std::max(eigen.eigenvalues()[1], 0.0));
    const double smallest = std::sqrt(std::max(eigen.eigenvalues()[0], 0.0));
    const std::string key = "camera " + std::to_string(camera) + " spread_px";
    if (largest < minimum_px)
      throw InputError(source, key, formatValue(largest),
                       "the marker stays at one place in this camera's image: does the camera see it at all?");
    if (smallest < minimum_px)
      throw InputError(source, key, formatValue(smallest),
                       "the samples lie on a line in this camera's image (spread across it below " +
                           formatValue(minimum_px) + " px): wave the marker in all directions and depths");
  }
}

/// Identifies every ball capture's frames with the solution so far and triangulates their balls
/// in camera 0 (unit baseline). `tight` once the known distances have shaped the solution.
void identifyBallFrames(std::span<const BallCapture> captures, const SelfCalibrationOptions& o, double threshold_px,
                        bool tight, State& state, std::vector<IdentificationCounts>& counts) {
  const Rig rig = rigOf(state, o, 1.0);
  state.ball_frames.clear();
  counts.assign(captures.size(), {});
  std::vector<double> scales;
  const IdentificationOptions options{threshold_px, tight ? 0.05 : 0.25};
  for (size_t k = 0; k < captures.size(); ++k) {
    for (const IdentifiedFrame& frame : identifyBalls(rig, captures[k], options, &counts[k])) {
      BallFrameState ball_frame;
      ball_frame.capture = static_cast<int>(k);
      ball_frame.frame = frame.frame;
      ball_frame.pixel = frame.pixel;
      for (size_t ball = 0; ball < kMaxBalls; ++ball)
        for (size_t i = 0; i < 3; ++i) ball_frame.points[3 * ball + i] = frame.point_world[ball][static_cast<Eigen::Index>(i)];
      state.ball_frames.push_back(ball_frame);
      for (const KnownDistance& d : captures[k].layout.distances)
        scales.push_back(d.length_m / (frame.point_world[static_cast<size_t>(d.ball_a)] -
                                       frame.point_world[static_cast<size_t>(d.ball_b)]).norm());
    }
  }
  if (!scales.empty()) {
    std::nth_element(scales.begin(), scales.begin() + static_cast<long>(scales.size() / 2), scales.end());
    state.scale = scales[scales.size() / 2];
  }
}

std::string namesOf(std::span<const BallCapture> captures) {
  std::string names;
  for (const BallCapture& capture : captures) names += (names.empty() ? "" : "+") + capture.layout.name;
  return names;
}

}  // namespace

Violations SelfCalibrationOptions::validate() const {
  Checks c;
  c.inRange("image_width", width_px, 16, 16384).inRange("image_height", height_px, 16, 16384);
  c.nonNegative("focal_guess_px", focal_guess_px).nonNegative("baseline_m", baseline_m);
  c.positive("known_distance_sigma_m", known_distance_sigma_m);
  c.positive("principal_point_sigma_px", principal_point_sigma_px).positive("robust_loss_px", robust_loss_px);
  c.positive("outlier_threshold_px", outlier_threshold_px).positive("ransac_threshold_px", ransac_threshold_px);
  c.atLeast("min_samples", min_samples, 10).positive("max_focal_sigma_pct", max_focal_sigma_pct);
  c.positive("max_rms_px", max_rms_px).inRange("max_outlier_fraction", max_outlier_fraction, 0.0, 1.0);
  c.atLeast("min_ball_frames", min_ball_frames, 1);
  return c.take();
}

SelfCalibrationResult selfCalibrate(std::span<const PointSample> samples, const SelfCalibrationOptions& o,
                                    const std::string& source, std::span<const BallCapture> captures) {
  throwIfInvalid("calibration options", o.validate());
  const int n = static_cast<int>(samples.size());
  if (n < o.min_samples)
    throw InputError(source, "samples", std::to_string(n), "too few: at least " + std::to_string(o.min_samples) + " are needed");
  const CameraModel image{[&] {
    CameraIntrinsics in;
    in.width_px = o.width_px;
    in.height_px = o.height_px;
    return in;
  }()};
  for (int i = 0; i < n; ++i)
    for (size_t camera = 0; camera < 2; ++camera)
      if (!image.inImage(samples[static_cast<size_t>(i)].pixel[camera]))
        throw InputError(source, "sample " + std::to_string(i + 1),
                         formatValue(samples[static_cast<size_t>(i)].pixel[camera].x()) + "," +
                             formatValue(samples[static_cast<size_t>(i)].pixel[camera].y()),
                         "pixel of camera " + std::to_string(camera) + " lies outside the " +
                             std::to_string(o.width_px) + "x" + std::to_string(o.height_px) + " image");
  checkSpread(samples, o, source);
  for (const BallCapture& capture : captures) checkBallCapture(capture, source);

  std::vector<bool> inlier;
  State state = initialEstimate(samples, o, inlier, source);
  SelfCalibrationResult result;
  double threshold_px = triangulateAndClassify(samples, o, state, inlier);
  // Robust adjustment from the nominal start, then outlier rejection against the refined
  // calibration and a re-solve until the inlier set settles; the covariance is that of the last
  // solution. Ball captures are identified with the epipolar geometry of the first round (good
  // even while the focal lengths are not: that round need not converge), then again, more
  // strictly, once their distances have shaped the solution.
  const auto frameSet = [](const State& s) {
    std::vector<std::pair<int, int>> frames;
    for (const BallFrameState& f : s.ball_frames) frames.emplace_back(f.capture, f.frame);
    return frames;
  };
  BundleOutcome outcome;
  std::vector<IdentificationCounts> counts(captures.size());
  double noise_px = 1.0;
  constexpr int kRounds = 6;
  bool settled = false;
  for (int round = 0; round < kRounds && !settled; ++round) {
    const int max_iterations = (round == 0 && !captures.empty()) ? 20 : 100;
    outcome = bundleAdjust(samples, captures, o, inlier, noise_px, state, max_iterations, false);
    noise_px = std::max(std::sqrt(outcome.variance_px2), 1e-3);
    result.bundle_iterations += outcome.iterations;
    const State solved = state;
    const std::vector<bool> before = inlier;
    std::fill(inlier.begin(), inlier.end(), true);
    threshold_px = triangulateAndClassify(samples, o, state, inlier);
    if (!captures.empty()) identifyBallFrames(captures, o, threshold_px, round > 0, state, counts);
    settled = inlier == before && frameSet(state) == frameSet(solved) && (captures.empty() || round > 0);
    if (settled) state = solved;
  }
  outcome = bundleAdjust(samples, captures, o, inlier, noise_px, state, settled ? 0 : 100, true);
  result.bundle_iterations += outcome.iterations;

  result.samples = n;
  result.inliers = countTrue(inlier);
  result.outliers = n - result.inliers;
  const double outlier_fraction = static_cast<double>(result.outliers) / n;
  if (outlier_fraction > o.max_outlier_fraction)
    throw InputError(source, "outliers", std::to_string(result.outliers) + " of " + std::to_string(n),
                     "more than " + formatValue(100.0 * o.max_outlier_fraction) + " % of the samples do not fit one calibration");
  if (result.inliers < o.min_samples)
    throw InputError(source, "inliers", std::to_string(result.inliers), "too few: at least " + std::to_string(o.min_samples) + " are needed");
  for (size_t k = 0; k < captures.size(); ++k) {
    BallCaptureReport report{captures[k].layout.name, counts[k], 0, 0.0};
    double sum = 0;
    int distances = 0;
    for (const BallFrameState& frame : state.ball_frames) {
      if (frame.capture != static_cast<int>(k)) continue;
      ++report.frames_used;
      for (const KnownDistance& d : captures[k].layout.distances) {
        const Eigen::Map<const Vec3> a(&frame.points[static_cast<size_t>(3 * d.ball_a)]);
        const Eigen::Map<const Vec3> b(&frame.points[static_cast<size_t>(3 * d.ball_b)]);
        const double error = state.scale * (a - b).norm() - d.length_m;
        sum += error * error;
        ++distances;
      }
    }
    report.distance_rms_m = std::sqrt(sum / std::max(distances, 1));
    if (report.frames_used < o.min_ball_frames) {
      const IdentificationCounts& c = report.identification;
      throw InputError(source, report.name + " frames",
                       std::to_string(report.frames_used) + " of " + std::to_string(c.frames) + " identified",
                       "too few (at least " + std::to_string(o.min_ball_frames) + "; " + std::to_string(c.wrong_blob_count) +
                           " without exactly " + std::to_string(captures[k].layout.balls) + " blobs per camera, " +
                           std::to_string(c.unpaired + c.mismatched) + " not fitting, " + std::to_string(c.ambiguous) +
                           " ambiguous): keep every ball in both views and apart from the others");
    }
    result.ball_captures.push_back(report);
  }
  const std::string advice = captures.empty()
                                 ? "converging cameras whose optical axes meet, and samples near one plane, leave it free: add a glove or "
                                   "wand capture (known distances), wave the marker through more depths, or tilt one camera"
                                 : "move the " + namesOf(captures) + " through more of the workspace, at many orientations and depths";
  if (!outcome.covariance_ok)
    throw InputError(source, "focal_sigma_pct", "undefined",
                     "the focal lengths are undetermined by this capture (rank-deficient bundle adjustment): " + advice);
  for (size_t camera = 0; camera < 2; ++camera) {
    CameraReport& report = result.cameras[camera];
    const CameraParameters& c = state.cameras[camera];
    report.focal_px = c.focal_px;
    report.focal_sigma_px = outcome.focal_sigma_px[camera];
    report.focal_sigma_pct = 100.0 * report.focal_sigma_px / c.focal_px;
    report.principal_px = Vec2(c.principal_px[0], c.principal_px[1]);
    report.principal_sigma_px = outcome.principal_sigma_px[camera];
    report.k1 = c.radial[0];
    report.k2 = c.radial[1];
    report.k1_sigma = outcome.radial_sigma[camera].x();
    report.k2_sigma = outcome.radial_sigma[camera].y();
    report.rms_px = outcome.rms_px[camera];
  }
  for (size_t camera = 0; camera < 2; ++camera) {
    const CameraReport& report = result.cameras[camera];
    if (!(report.focal_sigma_pct <= o.max_focal_sigma_pct))
      throw InputError(source, "camera " + std::to_string(camera) + " focal_sigma_pct", formatValue(report.focal_sigma_pct),
                       "the focal length is undetermined (must be at most " + formatValue(o.max_focal_sigma_pct) + " %); " + advice);
    if (!(report.rms_px <= o.max_rms_px))
      throw InputError(source, "camera " + std::to_string(camera) + " rms_px", formatValue(report.rms_px),
                       "reprojection error too large (must be at most " + formatValue(o.max_rms_px) + " px)");
  }
  result.rotation_sigma_deg = radToDeg(outcome.rotation_sigma_rad);
  result.translation_direction_sigma_deg = radToDeg(outcome.translation_direction_sigma_rad);
  double scale = 1.0;
  if (!captures.empty()) {
    result.distance_baseline_m = state.scale;
    result.distance_baseline_sigma_m = outcome.scale_sigma;
    scale = state.scale;
    result.scale_source = namesOf(captures);
  }
  if (o.baseline_m > 0) {
    scale = o.baseline_m;
    result.scale_source = "tape";
  }
  result.metric = o.baseline_m > 0 || !captures.empty();
  result.rig = rigOf(state, o, scale);
  throwIfInvalid(source, validateStereoRig(result.rig), "solution ");
  result.inlier = inlier;
  result.points_cam0.assign(samples.size(), Vec3::Zero());
  for (size_t i = 0; i < samples.size(); ++i)
    if (inlier[i]) result.points_cam0[i] = scale * state.points_cam0[i];
  return result;
}

std::string formatReport(const SelfCalibrationResult& r) {
  std::string text;
  char line[256];
  std::snprintf(line, sizeof line, "samples %d, inliers %d, outliers %d, bundle iterations %d\n", r.samples,
                r.inliers, r.outliers, r.bundle_iterations);
  text += line;
  for (size_t camera = 0; camera < 2; ++camera) {
    const CameraReport& c = r.cameras[camera];
    std::snprintf(line, sizeof line,
                  "camera %zu: f %.2f ± %.2f px (%.3f %%), c (%.2f ± %.2f, %.2f ± %.2f) px, k1 %.5f ± %.5f, k2 %.5f ± %.5f, "
                  "reprojection RMS %.3f px\n",
                  camera, c.focal_px, c.focal_sigma_px, c.focal_sigma_pct, c.principal_px.x(), c.principal_sigma_px.x(),
                  c.principal_px.y(), c.principal_sigma_px.y(), c.k1, c.k1_sigma, c.k2, c.k2_sigma, c.rms_px);
    text += line;
  }
  const Pose3 T_cam1_cam0 = r.rig.relativePose(0, 1);
  const Vec3 t = T_cam1_cam0.translation();
  std::snprintf(line, sizeof line,
                "baseline %.4f %s (scale: %s), rotation %.3f ± %.4f deg, translation direction (%.4f, %.4f, %.4f) ± %.4f deg\n",
                t.norm(), r.metric ? "m" : "(unknown scale: no --baseline-m, no glove or wand capture)",
                r.scale_source.c_str(), radToDeg(Eigen::AngleAxisd(T_cam1_cam0.linear()).angle()), r.rotation_sigma_deg,
                t.x() / t.norm(), t.y() / t.norm(), t.z() / t.norm(), r.translation_direction_sigma_deg);
  text += line;
  if (r.distance_baseline_m > 0) {
    std::snprintf(line, sizeof line, "baseline from the known distances %.5f ± %.5f m\n", r.distance_baseline_m,
                  r.distance_baseline_sigma_m);
    text += line;
  }
  for (const BallCaptureReport& b : r.ball_captures) {
    const IdentificationCounts& c = b.identification;
    std::snprintf(line, sizeof line,
                  "%s: %d frames, %d used (%d wrong blob count, %d unpaired, %d ambiguous, %d not fitting), "
                  "distance RMS %.3f mm\n",
                  b.name.c_str(), c.frames, b.frames_used, c.wrong_blob_count, c.unpaired, c.ambiguous, c.mismatched,
                  1e3 * b.distance_rms_m);
    text += line;
  }
  return text;
}

}  // namespace fingertrack::calibration
