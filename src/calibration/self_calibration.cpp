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

struct State {
  std::array<CameraParameters, 2> cameras;
  /// x_cam1 = R(angle_axis) · x_cam0 + translation, |translation| = 1.
  double angle_axis[3] = {0.0, 0.0, 0.0};
  double translation[3] = {1.0, 0.0, 0.0};
  std::vector<Vec3> points_cam0;
};

struct Camera0Residual {
  Vec2 observed;
  template <typename T>
  bool operator()(const T* focal, const T* principal, const T* radial, const T* point, T* residual) const {
    T pixel[2];
    projectRadial(focal[0], principal, radial, point, pixel);
    residual[0] = pixel[0] - T(observed.x());
    residual[1] = pixel[1] - T(observed.y());
    return true;
  }
};

struct Camera1Residual {
  Vec2 observed;
  template <typename T>
  bool operator()(const T* focal, const T* principal, const T* radial, const T* angle_axis,
                  const T* translation, const T* point, T* residual) const {
    T p_cam1[3];
    ceres::AngleAxisRotatePoint(angle_axis, point, p_cam1);
    for (int i = 0; i < 3; ++i) p_cam1[i] += translation[i];
    T pixel[2];
    projectRadial(focal[0], principal, radial, p_cam1, pixel);
    residual[0] = pixel[0] - T(observed.x());
    residual[1] = pixel[1] - T(observed.y());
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
  bool covariance_ok = false;
};

/// `noise_px` is the pixel noise sigma estimated so far: the pixel residuals carry unit weight,
/// so the prior is scaled by it to keep its intended strength against the data.
BundleOutcome bundleAdjust(std::span<const PointSample> samples, const SelfCalibrationOptions& o,
                           const std::vector<bool>& inlier, double noise_px, State& state,
                           bool with_covariance) {
  ceres::Problem problem;
  const auto loss = [&] { return new ceres::HuberLoss(o.robust_loss_px); };
  for (size_t i = 0; i < samples.size(); ++i) {
    if (!inlier[i]) continue;
    CameraParameters& c0 = state.cameras[0];
    CameraParameters& c1 = state.cameras[1];
    double* point = state.points_cam0[i].data();
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<Camera0Residual, 2, 1, 2, 2, 3>(new Camera0Residual{samples[i].pixel[0]}),
        loss(), &c0.focal_px, c0.principal_px, c0.radial, point);
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<Camera1Residual, 2, 1, 2, 2, 3, 3, 3>(new Camera1Residual{samples[i].pixel[1]}),
        loss(), &c1.focal_px, c1.principal_px, c1.radial, state.angle_axis, state.translation, point);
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
  solver_options.max_num_iterations = 100;
  // The focal lengths lie in a flat valley of the cost: default tolerances stop early, near
  // the start.
  solver_options.function_tolerance = 1e-15;
  solver_options.parameter_tolerance = 1e-14;
  solver_options.gradient_tolerance = 1e-16;
  solver_options.num_threads = 1;
  solver_options.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);

  BundleOutcome outcome;
  outcome.iterations = static_cast<int>(summary.iterations.size());
  std::array<double, 2> sum_squares{0, 0};
  int count = 0;
  const Pose3 T_cam1_cam0 = cam1FromCam0(state);
  for (size_t i = 0; i < samples.size(); ++i) {
    if (!inlier[i]) continue;
    ++count;
    const Vec3 p_cam[2] = {state.points_cam0[i], T_cam1_cam0 * state.points_cam0[i]};
    for (size_t camera = 0; camera < 2; ++camera) {
      const CameraParameters& c = state.cameras[camera];
      Vec2 pixel;
      projectRadial(c.focal_px, c.principal_px, c.radial, p_cam[camera].data(), pixel.data());
      sum_squares[camera] += (pixel - samples[i].pixel[camera]).squaredNorm();
    }
  }
  for (size_t camera = 0; camera < 2; ++camera) outcome.rms_px[camera] = std::sqrt(sum_squares[camera] / std::max(count, 1));
  const int parameters = 3 * count + 2 * (o.solve_k2 ? 5 : 4) + 5;
  const int residuals = 4 * count;
  outcome.variance_px2 = (sum_squares[0] + sum_squares[1]) / std::max(residuals - parameters, 1);
  if (!with_covariance) return outcome;

  ceres::Covariance::Options covariance_options;
  covariance_options.algorithm_type = ceres::SPARSE_QR;
  covariance_options.num_threads = 1;
  ceres::Covariance covariance(covariance_options);
  std::vector<std::pair<const double*, const double*>> blocks;
  for (const CameraParameters& c : state.cameras) {
    blocks.emplace_back(&c.focal_px, &c.focal_px);
    blocks.emplace_back(c.principal_px, c.principal_px);
  }
  outcome.covariance_ok = covariance.Compute(blocks, &problem);
  if (!outcome.covariance_ok) return outcome;
  for (size_t camera = 0; camera < 2; ++camera) {
    const CameraParameters& c = state.cameras[camera];
    double focal_variance = 0.0;
    double principal[4];
    covariance.GetCovarianceBlock(&c.focal_px, &c.focal_px, &focal_variance);
    covariance.GetCovarianceBlock(c.principal_px, c.principal_px, principal);
    outcome.focal_sigma_px[camera] = std::sqrt(focal_variance * outcome.variance_px2);
    outcome.principal_sigma_px[camera] = Vec2(std::sqrt(principal[0] * outcome.variance_px2),
                                              std::sqrt(principal[3] * outcome.variance_px2));
  }
  return outcome;
}

int countTrue(const std::vector<bool>& flags) { return static_cast<int>(std::count(flags.begin(), flags.end(), true)); }

}  // namespace

Violations SelfCalibrationOptions::validate() const {
  Checks c;
  c.inRange("image_width", width_px, 16, 16384).inRange("image_height", height_px, 16, 16384);
  c.nonNegative("focal_guess_px", focal_guess_px).nonNegative("baseline_m", baseline_m);
  c.positive("principal_point_sigma_px", principal_point_sigma_px).positive("robust_loss_px", robust_loss_px);
  c.positive("outlier_threshold_px", outlier_threshold_px).positive("ransac_threshold_px", ransac_threshold_px);
  c.atLeast("min_samples", min_samples, 10).positive("max_focal_sigma_pct", max_focal_sigma_pct);
  c.positive("max_rms_px", max_rms_px).inRange("max_outlier_fraction", max_outlier_fraction, 0.0, 1.0);
  return c.take();
}

SelfCalibrationResult selfCalibrate(std::span<const PointSample> samples, const SelfCalibrationOptions& o,
                                    const std::string& source) {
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

  std::vector<bool> inlier;
  State state = initialEstimate(samples, o, inlier, source);
  SelfCalibrationResult result;
  triangulateAndClassify(samples, o, state, inlier);
  // Robust adjustment from the nominal start, then outlier rejection against the refined
  // calibration and a re-solve until the inlier set settles.
  BundleOutcome outcome;
  double noise_px = 1.0;
  for (int round = 0; round < 4; ++round) {
    outcome = bundleAdjust(samples, o, inlier, noise_px, state, false);
    noise_px = std::max(std::sqrt(outcome.variance_px2), 1e-3);
    result.bundle_iterations += outcome.iterations;
    const std::vector<bool> before = inlier;
    std::fill(inlier.begin(), inlier.end(), true);
    triangulateAndClassify(samples, o, state, inlier);
    if (inlier == before) break;
  }
  outcome = bundleAdjust(samples, o, inlier, noise_px, state, true);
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
  if (!outcome.covariance_ok)
    throw InputError(source, "focal_sigma_pct", "undefined",
                     "the focal lengths are undetermined by this capture (rank-deficient bundle adjustment): wave the marker through more depths and directions");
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
    report.rms_px = outcome.rms_px[camera];
  }
  for (size_t camera = 0; camera < 2; ++camera) {
    const CameraReport& report = result.cameras[camera];
    if (!(report.focal_sigma_pct <= o.max_focal_sigma_pct))
      throw InputError(source, "camera " + std::to_string(camera) + " focal_sigma_pct", formatValue(report.focal_sigma_pct),
                       "the focal length is undetermined (must be at most " + formatValue(o.max_focal_sigma_pct) +
                           " %); converging cameras whose optical axes meet, and samples near one plane, leave it free: "
                           "wave the marker through more depths, or tilt one camera");
    if (!(report.rms_px <= o.max_rms_px))
      throw InputError(source, "camera " + std::to_string(camera) + " rms_px", formatValue(report.rms_px),
                       "reprojection error too large (must be at most " + formatValue(o.max_rms_px) + " px)");
  }
  const double scale = o.baseline_m > 0 ? o.baseline_m : 1.0;
  result.metric = o.baseline_m > 0;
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
                  "camera %zu: f %.2f ± %.2f px (%.3f %%), c (%.2f ± %.2f, %.2f ± %.2f) px, k1 %.5f, k2 %.5f, "
                  "reprojection RMS %.3f px\n",
                  camera, c.focal_px, c.focal_sigma_px, c.focal_sigma_pct, c.principal_px.x(), c.principal_sigma_px.x(),
                  c.principal_px.y(), c.principal_sigma_px.y(), c.k1, c.k2, c.rms_px);
    text += line;
  }
  const Pose3 T_cam1_cam0 = r.rig.relativePose(0, 1);
  const Vec3 t = T_cam1_cam0.translation();
  std::snprintf(line, sizeof line, "baseline %.4f %s, rotation %.3f deg, translation direction (%.4f, %.4f, %.4f)\n",
                t.norm(), r.metric ? "m" : "(unknown scale: no --baseline-m)",
                radToDeg(Eigen::AngleAxisd(T_cam1_cam0.linear()).angle()), t.x() / t.norm(), t.y() / t.norm(),
                t.z() / t.norm());
  text += line;
  return text;
}

}  // namespace fingertrack::calibration
