#include "fingertrack/stereo/epipolar.hpp"

#include <algorithm>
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

namespace {

/// The bucketing only has to be conservative: these widen every bound far beyond the rounding
/// of the quantities compared (relative 1e-15), so no pair the exact test accepts is missed.
constexpr double kToleranceSlack = 1.0 + 1e-6;
constexpr double kAngleSlack = 1e-9;
/// A ray of a this close (relative) to the baseline has no defined epipolar plane; it is tested
/// against every point of b, as before.
constexpr double kMinPerpendicularFraction = 1e-9;
constexpr int kMinBuckets = 16;
constexpr int kMaxBuckets = 1024;
constexpr double kPi = 3.14159265358979323846;

/// The pencil of epipolar planes through the baseline, in camera b's frame: a plane is its angle
/// in [0, π) about the baseline, measured in the basis (u, v) perpendicular to it. Unlike the
/// epipole's image position this stays defined for a rectified (parallel) rig.
struct EpipolarPencil {
  Mat3 R_camb_cama;
  Vec3 u, v;

  EpipolarPencil(const Rig& rig, CameraIndex a, CameraIndex b) {
    const Pose3 T_camb_cama =
        rig.camera(b).T_world_cam.inverse(Eigen::Isometry) * rig.camera(a).T_world_cam;
    R_camb_cama = T_camb_cama.linear();
    const Vec3 baseline = T_camb_cama.translation().normalized();
    u = baseline.unitOrthogonal();
    v = baseline.cross(u);
  }

  /// Angle of the plane through the baseline and `direction` (camera b frame); false when the
  /// direction is (nearly) along the baseline. `perpendicular` gets its distance from the
  /// baseline axis.
  bool angle(const Vec3& direction, double& angle_rad, double& perpendicular) const {
    const double pu = direction.dot(u);
    const double pv = direction.dot(v);
    perpendicular = std::hypot(pu, pv);
    if (!(perpendicular > kMinPerpendicularFraction * direction.norm())) return false;
    angle_rad = std::atan2(pv, pu);
    if (angle_rad < 0.0) angle_rad += kPi;
    if (angle_rad >= kPi) angle_rad -= kPi;
    return true;
  }
};

/// Smallest singular value of the pixel-per-normalised Jacobian of camera b at `point`: the
/// pixel distance epipolarDistancePx reports is at least this times the normalised distance.
double minPixelScale(const CameraModel& camera, const ImagePoint& point) {
  Mat2 d_distorted_d_normalized;
  camera.distort(point.normalized, &d_distorted_d_normalized);
  Mat2 jacobian = d_distorted_d_normalized;
  jacobian.row(0) *= camera.intrinsics().fx_px;
  jacobian.row(1) *= camera.intrinsics().fy_px;
  const double frobenius_squared = jacobian.squaredNorm();
  const double determinant = std::abs(jacobian.determinant());
  const double largest = std::sqrt(
      0.5 * (frobenius_squared +
             std::sqrt(std::max(0.0, frobenius_squared * frobenius_squared -
                                         4.0 * determinant * determinant))));
  return largest > 0.0 ? determinant / largest : 0.0;
}

int wrapBucket(long bucket, int buckets) {
  const long wrapped = bucket % buckets;
  return static_cast<int>(wrapped < 0 ? wrapped + buckets : wrapped);
}

void findCandidates(const Rig& rig, CameraIndex a, CameraIndex b,
                    std::span<const ImagePoint> points_a, std::span<const ImagePoint> points_b,
                    const std::uint8_t* usable_a, const std::uint8_t* usable_b,
                    const EpipolarOptions& options, StereoScratch& scratch,
                    std::vector<StereoCandidate>& out) {
  out.clear();
  if (a == b || a < 0 || b < 0 || a >= rig.cameraCount() || b >= rig.cameraCount()) return;
  if (points_a.empty() || points_b.empty()) return;
  const Mat3 essential_ab = rig.essential(a, b);
  const CameraModel& camera_b = rig.camera(b).model;
  const Pose3 T_cama_world = rig.camera(a).T_world_cam.inverse(Eigen::Isometry);
  const Pose3 T_camb_world = rig.camera(b).T_world_cam.inverse(Eigen::Isometry);
  const auto depth_allowed = [&](double depth) {
    return depth >= options.min_depth && depth <= options.max_depth;
  };
  const EpipolarPencil pencil(rig, a, b);

  // Bucket b's points: point j can be within band_px of the line of plane angle φ only if
  // |sin(φ − φ_j)| ≤ tolerance_j / r_j, r_j its distance from the baseline axis (the normalised
  // distance from the line is ≥ r_j·|sin Δφ|) and tolerance_j = band_px / (smallest pixel scale).
  const size_t count_b = points_b.size();
  const int buckets = std::clamp(static_cast<int>(4 * count_b), kMinBuckets, kMaxBuckets);
  const double bucket_width = kPi / buckets;
  scratch.first_bucket.resize(count_b);
  scratch.bucket_span.resize(count_b);
  scratch.bucket_start.assign(static_cast<size_t>(buckets) + 1, 0);
  for (size_t j = 0; j < count_b; ++j) {
    int first = 0;
    int span = 0;
    if (usable_b == nullptr || usable_b[j] != 0) {
      span = buckets;  // unless it is narrower: every bucket
      double angle_rad = 0.0;
      double perpendicular = 0.0;
      const double scale = minPixelScale(camera_b, points_b[j]);
      if (scale > 0.0 &&
          pencil.angle(points_b[j].normalized.homogeneous(), angle_rad, perpendicular)) {
        const double sine = options.band_px * kToleranceSlack / (scale * perpendicular);
        if (sine < 1.0) {
          const double half_width = std::asin(sine) + kAngleSlack;
          const auto lo = static_cast<long>(std::floor((angle_rad - half_width) / bucket_width));
          const auto hi = static_cast<long>(std::floor((angle_rad + half_width) / bucket_width));
          if (hi - lo + 1 < buckets) {
            first = wrapBucket(lo, buckets);
            span = static_cast<int>(hi - lo + 1);
          }
        }
      }
    }
    scratch.first_bucket[j] = first;
    scratch.bucket_span[j] = span;
    for (int k = 0; k < span; ++k) ++scratch.bucket_start[static_cast<size_t>((first + k) % buckets) + 1];
  }
  for (int k = 0; k < buckets; ++k) {
    scratch.bucket_start[static_cast<size_t>(k) + 1] += scratch.bucket_start[static_cast<size_t>(k)];
  }
  scratch.bucket_points.resize(static_cast<size_t>(scratch.bucket_start.back()));
  // Filling in ascending j keeps every bucket sorted: the candidates come out in the same order
  // as from the loop over all pairs.
  for (size_t j = 0; j < count_b; ++j) {
    for (int k = 0; k < scratch.bucket_span[j]; ++k) {
      const size_t bucket = static_cast<size_t>((scratch.first_bucket[j] + k) % buckets);
      scratch.bucket_points[static_cast<size_t>(scratch.bucket_start[bucket]++)] = static_cast<int>(j);
    }
  }
  // The fill advanced each start to the next bucket's: shift back.
  for (int k = buckets; k > 0; --k) {
    scratch.bucket_start[static_cast<size_t>(k)] = scratch.bucket_start[static_cast<size_t>(k) - 1];
  }
  scratch.bucket_start[0] = 0;

  std::array<TriangulationInput, 2> pair{TriangulationInput{a, {}}, TriangulationInput{b, {}}};
  const auto test = [&](size_t i, size_t j) {
    const std::optional<double> distance_px =
        epipolarDistancePx(camera_b, essential_ab, points_a[i], points_b[j]);
    if (!distance_px || *distance_px > options.band_px) return;
    pair[1].point = points_b[j];
    double rms_px = 0.0;
    const std::optional<Vec3> p_world = triangulate(rig, pair, &rms_px);
    if (!p_world || !(rms_px <= options.max_reprojection_px)) return;
    if (!depth_allowed(cameraDepth(T_cama_world, *p_world)) ||
        !depth_allowed(cameraDepth(T_camb_world, *p_world))) {
      return;
    }
    out.push_back({a, b, static_cast<int>(i), static_cast<int>(j), *p_world, *distance_px,
                   rms_px});
  };
  for (size_t i = 0; i < points_a.size(); ++i) {
    if (usable_a != nullptr && usable_a[i] == 0) continue;
    pair[0].point = points_a[i];
    double angle_rad = 0.0;
    double perpendicular = 0.0;
    if (!pencil.angle(pencil.R_camb_cama * points_a[i].normalized.homogeneous(), angle_rad,
                      perpendicular)) {
      for (size_t j = 0; j < count_b; ++j) {
        if (usable_b == nullptr || usable_b[j] != 0) test(i, j);
      }
      continue;
    }
    const auto bucket = static_cast<size_t>(
        wrapBucket(static_cast<long>(std::floor(angle_rad / bucket_width)), buckets));
    for (int k = scratch.bucket_start[bucket]; k < scratch.bucket_start[bucket + 1]; ++k) {
      test(i, static_cast<size_t>(scratch.bucket_points[static_cast<size_t>(k)]));
    }
  }
}

/// Marks the points within gate_px of one of `predicted` pixels.
void gatePoints(std::span<const ImagePoint> points, std::span<const Vec2> predicted,
                double gate_px, std::vector<std::uint8_t>& usable) {
  usable.assign(points.size(), 0);
  const double gate_squared = gate_px * gate_px;
  for (size_t i = 0; i < points.size(); ++i) {
    for (const Vec2& pixel : predicted) {
      if ((points[i].pixel - pixel).squaredNorm() <= gate_squared) {
        usable[i] = 1;
        break;
      }
    }
  }
}

void projectPredicted(const Rig& rig, CameraIndex camera, std::span<const Vec3> predicted_world,
                      std::vector<Vec2>& out) {
  out.clear();
  for (const Vec3& p : predicted_world) {
    const std::optional<Vec2> pixel = rig.project(camera, p);
    if (pixel && pixel->allFinite()) out.push_back(*pixel);
  }
}

}  // namespace

void findStereoCandidates(const Rig& rig, CameraIndex a, CameraIndex b,
                          std::span<const ImagePoint> points_a, std::span<const ImagePoint> points_b,
                          const EpipolarOptions& options, StereoScratch& scratch,
                          std::vector<StereoCandidate>& out) {
  findCandidates(rig, a, b, points_a, points_b, nullptr, nullptr, options, scratch, out);
}

void findStereoCandidates(const Rig& rig, CameraIndex a, CameraIndex b,
                          std::span<const ImagePoint> points_a, std::span<const ImagePoint> points_b,
                          const EpipolarOptions& options, std::vector<StereoCandidate>& out) {
  thread_local StereoScratch scratch;
  findCandidates(rig, a, b, points_a, points_b, nullptr, nullptr, options, scratch, out);
}

void findStereoCandidatesNearPrior(const Rig& rig, CameraIndex a, CameraIndex b,
                                   std::span<const ImagePoint> points_a,
                                   std::span<const ImagePoint> points_b,
                                   std::span<const Vec3> predicted_world, double gate_px,
                                   const EpipolarOptions& options, StereoScratch& scratch,
                                   std::vector<StereoCandidate>& out) {
  out.clear();
  if (a == b || a < 0 || b < 0 || a >= rig.cameraCount() || b >= rig.cameraCount()) return;
  projectPredicted(rig, a, predicted_world, scratch.predicted_a);
  projectPredicted(rig, b, predicted_world, scratch.predicted_b);
  gatePoints(points_a, scratch.predicted_a, gate_px, scratch.usable_a);
  gatePoints(points_b, scratch.predicted_b, gate_px, scratch.usable_b);
  findCandidates(rig, a, b, points_a, points_b, scratch.usable_a.data(), scratch.usable_b.data(),
                 options, scratch, out);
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
