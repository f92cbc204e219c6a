#include "fingertrack/stereo/epipolar.hpp"

#include <array>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace fingertrack {

namespace {

constexpr int kMaxRefineIterations = 8;
/// Gauss-Newton stops once a step moves the point by less than this (metres): far below any
/// triangulation accuracy, so the refinement has converged.
constexpr double kConvergedStep = 1e-13;
/// |w| of the unit homogeneous DLT solution below this is a point at infinity (parallel rays).
constexpr double kMinHomogeneousW = 1e-9;
/// Smallest/largest eigenvalue of the Gauss-Newton normal matrix below this: the depth along the
/// rays is unobservable (rays parallel to numerical precision).
constexpr double kMinNormalMatrixConditioning = 1e-14;

/// Normal equations of the pixel reprojection error at `p_world`. False when the point is
/// behind (or on) one of the cameras.
bool accumulateNormalEquations(const Rig& rig, std::span<const TriangulationInput> observations,
                               const Vec3& p_world, Mat3& normal_matrix, Vec3& gradient,
                               double& squared_residual_sum) {
  normal_matrix.setZero();
  gradient.setZero();
  squared_residual_sum = 0.0;
  for (const TriangulationInput& observation : observations) {
    Mat23 d_pixel_d_world;
    const std::optional<Vec2> pixel = rig.project(observation.camera, p_world, &d_pixel_d_world);
    if (!pixel) return false;
    const Vec2 residual = *pixel - observation.point.pixel;
    normal_matrix.noalias() += d_pixel_d_world.transpose() * d_pixel_d_world;
    gradient.noalias() += d_pixel_d_world.transpose() * residual;
    squared_residual_sum += residual.squaredNorm();
  }
  return true;
}

std::optional<Vec3> linearTriangulation(const Rig& rig,
                                        std::span<const TriangulationInput> observations) {
  // Σ AᵀA of the DLT rows x·P₃ − P₁, y·P₃ − P₂; its null vector is the homogeneous point.
  Eigen::Matrix4d normal = Eigen::Matrix4d::Zero();
  for (const TriangulationInput& observation : observations) {
    const Eigen::Matrix<double, 3, 4> projection = rig.normalizedProjection(observation.camera);
    const Vec2& x = observation.point.normalized;
    const Eigen::Matrix<double, 1, 4> row_u = x.x() * projection.row(2) - projection.row(0);
    const Eigen::Matrix<double, 1, 4> row_v = x.y() * projection.row(2) - projection.row(1);
    normal.noalias() += row_u.transpose() * row_u + row_v.transpose() * row_v;
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(normal);
  if (solver.info() != Eigen::Success) return std::nullopt;
  const Eigen::Vector4d homogeneous = solver.eigenvectors().col(0);
  if (!(std::abs(homogeneous.w()) > kMinHomogeneousW)) return std::nullopt;
  return Vec3(homogeneous.head<3>() / homogeneous.w());
}

double cameraDepth(const Pose3& T_cam_world, const Vec3& p_world) {
  return T_cam_world.linear().row(2).dot(p_world) + T_cam_world.translation().z();
}

}  // namespace

Violations EpipolarOptions::validate() const {
  Checks checks;
  checks.positive("band_px", band_px)
      .positive("min_depth", min_depth)
      .positive("max_depth", max_depth)
      .require(!(max_depth <= min_depth), "max_depth", formatValue(max_depth),
               "must be > min_depth")
      .positive("max_reprojection_px", max_reprojection_px);
  return checks.take();
}

void undistortPoints(const CameraModel& camera, std::span<const Vec2> pixels,
                     std::vector<ImagePoint>& out) {
  out.resize(pixels.size());
  for (size_t i = 0; i < pixels.size(); ++i) {
    out[i].pixel = pixels[i];
    out[i].normalized = camera.pixelToNormalized(pixels[i]);
  }
}

std::optional<double> epipolarDistancePx(const CameraModel& camera_b, const Mat3& essential_ab,
                                         const ImagePoint& point_a, const ImagePoint& point_b) {
  const Vec3 line = essential_ab * point_a.normalized.homogeneous();
  const double line_norm = line.head<2>().norm();
  if (!(line_norm > 0.0)) return std::nullopt;
  const double distance_normalized = line.dot(point_b.normalized.homogeneous()) / line_norm;

  // The line is straight in normalised coordinates but curved in pixels. Locally, pixel offsets
  // are J·(normalised offsets) with J = diag(f)·d distort; the pixel distance from the curve is
  // the offset's component normal to the curve's tangent J·t: |d|·|det J| / |J·t|.
  Mat2 d_distorted_d_normalized;
  camera_b.distort(point_b.normalized, &d_distorted_d_normalized);
  const CameraIntrinsics& intrinsics = camera_b.intrinsics();
  Mat2 d_pixel_d_normalized = d_distorted_d_normalized;
  d_pixel_d_normalized.row(0) *= intrinsics.fx_px;
  d_pixel_d_normalized.row(1) *= intrinsics.fy_px;
  const Vec2 tangent(-line.y() / line_norm, line.x() / line_norm);
  const double tangent_px = (d_pixel_d_normalized * tangent).norm();
  if (!(tangent_px > 0.0)) return std::nullopt;
  const double distance_px =
      std::abs(distance_normalized) * std::abs(d_pixel_d_normalized.determinant()) / tangent_px;
  if (!std::isfinite(distance_px)) return std::nullopt;
  return distance_px;
}

void findStereoCandidates(const Rig& rig, CameraIndex a, CameraIndex b,
                          std::span<const ImagePoint> points_a, std::span<const ImagePoint> points_b,
                          const EpipolarOptions& options, std::vector<StereoCandidate>& out) {
  out.clear();
  if (a == b || a < 0 || b < 0 || a >= rig.cameraCount() || b >= rig.cameraCount()) return;
  const Mat3 essential_ab = rig.essential(a, b);
  const CameraModel& camera_b = rig.camera(b).model;
  const Pose3 T_cama_world = rig.camera(a).T_world_cam.inverse(Eigen::Isometry);
  const Pose3 T_camb_world = rig.camera(b).T_world_cam.inverse(Eigen::Isometry);
  const auto depth_allowed = [&](double depth) {
    return depth >= options.min_depth && depth <= options.max_depth;
  };

  std::array<TriangulationInput, 2> pair{TriangulationInput{a, {}}, TriangulationInput{b, {}}};
  for (size_t i = 0; i < points_a.size(); ++i) {
    pair[0].point = points_a[i];
    for (size_t j = 0; j < points_b.size(); ++j) {
      const std::optional<double> distance_px =
          epipolarDistancePx(camera_b, essential_ab, points_a[i], points_b[j]);
      if (!distance_px || *distance_px > options.band_px) continue;
      pair[1].point = points_b[j];
      double rms_px = 0.0;
      const std::optional<Vec3> p_world = triangulate(rig, pair, &rms_px);
      if (!p_world || !(rms_px <= options.max_reprojection_px)) continue;
      if (!depth_allowed(cameraDepth(T_cama_world, *p_world)) ||
          !depth_allowed(cameraDepth(T_camb_world, *p_world))) {
        continue;
      }
      out.push_back({a, b, static_cast<int>(i), static_cast<int>(j), *p_world, *distance_px,
                     rms_px});
    }
  }
}

std::optional<Vec3> triangulate(const Rig& rig, std::span<const TriangulationInput> observations,
                                double* reprojection_rms_px) {
  if (observations.size() < 2) return std::nullopt;
  for (const TriangulationInput& observation : observations) {
    if (observation.camera < 0 || observation.camera >= rig.cameraCount()) return std::nullopt;
    if (!observation.point.normalized.allFinite() || !observation.point.pixel.allFinite()) {
      return std::nullopt;
    }
  }
  std::optional<Vec3> p_world = linearTriangulation(rig, observations);
  if (!p_world) return std::nullopt;

  Mat3 normal_matrix;
  Vec3 gradient;
  double squared_residual_sum = 0.0;
  for (int iteration = 0; iteration < kMaxRefineIterations; ++iteration) {
    if (!accumulateNormalEquations(rig, observations, *p_world, normal_matrix, gradient,
                                   squared_residual_sum)) {
      return std::nullopt;
    }
    const Eigen::LDLT<Mat3> ldlt(normal_matrix);
    const Vec3 pivots = ldlt.vectorD();
    if (ldlt.info() != Eigen::Success ||
        !(pivots.minCoeff() > kMinNormalMatrixConditioning * pivots.maxCoeff())) {
      return std::nullopt;
    }
    const Vec3 step = -ldlt.solve(gradient);
    if (!step.allFinite()) return std::nullopt;
    *p_world += step;
    if (step.norm() < kConvergedStep) break;
  }
  if (!accumulateNormalEquations(rig, observations, *p_world, normal_matrix, gradient,
                                 squared_residual_sum) ||
      !p_world->allFinite()) {
    return std::nullopt;
  }
  if (reprojection_rms_px != nullptr) {
    *reprojection_rms_px =
        std::sqrt(squared_residual_sum / static_cast<double>(observations.size()));
  }
  return p_world;
}

}  // namespace fingertrack
