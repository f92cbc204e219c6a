#include "fingertrack/stereo/epipolar.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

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

/// Two doubles processed as one (SSE2 on x86-64, generic vector code elsewhere): the square roots
/// and divisions of two blobs cost those of one in the per-blob passes of the candidate search.
/// Every operation is the scalar one per lane, so the Jacobians and epipolar lines come out bit
/// for bit as pixelJacobian's and epipolarLine's. (Pairs of pairings in lanes gained nothing.)
using Lanes = double __attribute__((vector_size(2 * sizeof(double))));
using LaneMask = std::int64_t __attribute__((vector_size(2 * sizeof(double))));
constexpr size_t kLaneCount = 2;

Lanes laneSqrt(Lanes value) {
#if defined(__SSE2__)
  return _mm_sqrt_pd(value);
#else
  return Lanes{std::sqrt(value[0]), std::sqrt(value[1])};
#endif
}

/// Per lane: mask ? value : otherwise.
Lanes laneSelect(LaneMask mask, Lanes value, Lanes otherwise) {
  return reinterpret_cast<Lanes>((reinterpret_cast<LaneMask>(value) & mask) |
                                 (reinterpret_cast<LaneMask>(otherwise) & ~mask));
}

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

/// The Gauss-Newton step of the normal equations, by the adjugate of the 3×3 normal matrix;
/// false when it is ill-conditioned (the depth along the rays is unobservable). For a positive
/// definite matrix λ_min / λ_max ≥ det / trace³, so the test below bounds the conditioning.
bool gaussNewtonStep(const Mat3& normal_matrix, const Vec3& gradient, Vec3& step) {
  const Mat3& h = normal_matrix;
  const double c00 = h(1, 1) * h(2, 2) - h(1, 2) * h(1, 2);
  const double c01 = h(0, 2) * h(1, 2) - h(0, 1) * h(2, 2);
  const double c02 = h(0, 1) * h(1, 2) - h(0, 2) * h(1, 1);
  const double c11 = h(0, 0) * h(2, 2) - h(0, 2) * h(0, 2);
  const double c12 = h(0, 1) * h(0, 2) - h(0, 0) * h(1, 2);
  const double c22 = h(0, 0) * h(1, 1) - h(0, 1) * h(0, 1);
  const double determinant = h(0, 0) * c00 + h(0, 1) * c01 + h(0, 2) * c02;
  const double trace = h.trace();
  if (!(determinant > kMinNormalMatrixConditioning * trace * trace * trace)) return false;
  const Vec3& g = gradient;
  step = Vec3(c00 * g.x() + c01 * g.y() + c02 * g.z(), c01 * g.x() + c11 * g.y() + c12 * g.z(),
              c02 * g.x() + c12 * g.y() + c22 * g.z()) /
         -determinant;
  return step.allFinite();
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

namespace {

/// d pixel / d normalised point of `camera` at `normalized`: diag(f) · d distort.
Mat2 pixelJacobian(const CameraModel& camera, const Vec2& normalized) {
  Mat2 d_distorted_d_normalized;
  camera.distort(normalized, &d_distorted_d_normalized);
  Mat2 d_pixel_d_normalized = d_distorted_d_normalized;
  d_pixel_d_normalized.row(0) *= camera.intrinsics().fx_px;
  d_pixel_d_normalized.row(1) *= camera.intrinsics().fy_px;
  return d_pixel_d_normalized;
}

/// The epipolar line E·(x, y, 1) of a point of a in normalised coordinates of b, with the
/// square of the norm of its normal; written once for a point and for lanes of points.
template <class Real>
[[gnu::always_inline]] inline void epipolarLineAt(const Mat3& essential_ab, Real x, Real y,
                                                  Real& l0, Real& l1, Real& l2, Real& normal_squared) {
  l0 = essential_ab(0, 0) * x + essential_ab(0, 1) * y + essential_ab(0, 2);
  l1 = essential_ab(1, 0) * x + essential_ab(1, 1) * y + essential_ab(1, 2);
  l2 = essential_ab(2, 0) * x + essential_ab(2, 1) * y + essential_ab(2, 2);
  normal_squared = l0 * l0 + l1 * l1;
}

/// The epipolar line of a point of a in normalised coordinates of b; false when it is undefined
/// (the point at the epipole).
bool epipolarLine(const Mat3& essential_ab, const ImagePoint& point_a, Vec3& line) {
  double normal_squared = 0.0;
  epipolarLineAt(essential_ab, point_a.normalized.x(), point_a.normalized.y(), line.x(), line.y(),
                 line.z(), normal_squared);
  return normal_squared > 0.0;
}

/// Pixel distance in b of `point_b` from the epipolar line `line` (normalised coordinates of b),
/// with J = d pixel / d normalised point at point_b; nullopt where it is undefined.
///
/// The line is straight in normalised coordinates but curved in pixels. Locally, pixel offsets
/// are J·(normalised offsets) with J = diag(f)·d distort; the pixel distance from the curve is
/// the offset's component normal to the curve's tangent J·t: |l·x|/|l_xy| · |det J| / |J·t|
/// with t = (−l_y, l_x)/|l_xy|, in which the norm of the line's normal cancels.
std::optional<double> distanceFromLinePx(const Vec3& line, const Mat2& d_pixel_d_normalized,
                                         const ImagePoint& point_b) {
  const Mat2& j = d_pixel_d_normalized;
  const double along = line.x() * point_b.normalized.x() + line.y() * point_b.normalized.y() + line.z();
  const double tangent_x = j(0, 1) * line.x() - j(0, 0) * line.y();
  const double tangent_y = j(1, 1) * line.x() - j(1, 0) * line.y();
  const double determinant = j(0, 0) * j(1, 1) - j(1, 0) * j(0, 1);
  const double distance_px = std::abs(along) * std::abs(determinant) /
                             std::sqrt(tangent_x * tangent_x + tangent_y * tangent_y);
  if (!std::isfinite(distance_px)) return std::nullopt;
  return distance_px;
}

}  // namespace

std::optional<double> epipolarDistancePx(const CameraModel& camera_b, const Mat3& essential_ab,
                                         const ImagePoint& point_a, const ImagePoint& point_b) {
  Vec3 line;
  if (!epipolarLine(essential_ab, point_a, line)) return std::nullopt;
  return distanceFromLinePx(line, pixelJacobian(camera_b, point_b.normalized), point_b);
}

StereoPairGeometry::StereoPairGeometry(const Rig& rig, CameraIndex a, CameraIndex b)
    : camera_a(a), camera_b(b) {
  if (a == b || a < 0 || b < 0 || a >= rig.cameraCount() || b >= rig.cameraCount()) return;
  model_a = rig.camera(a).model;
  model_b = rig.camera(b).model;
  T_world_cama = rig.camera(a).T_world_cam;
  T_cama_world = T_world_cama.inverse(Eigen::Isometry);
  T_camb_world = rig.camera(b).T_world_cam.inverse(Eigen::Isometry);
  T_camb_cama = T_camb_world * T_world_cama;
  R_cama_camb = T_camb_cama.linear().transpose();
  centre_b_cama = -(R_cama_camb * T_camb_cama.translation());
  essential_ab = rig.essential(a, b);
  const double baseline_length = T_camb_cama.translation().norm();
  if (!(baseline_length > 0.0) || !std::isfinite(baseline_length)) return;
  const Vec3 baseline = T_camb_cama.translation() / baseline_length;
  pencil_u = baseline.unitOrthogonal();
  pencil_v = baseline.cross(pencil_u);
  valid = true;
}

namespace {

/// Rays meeting at less than this angle (its sine) have no useful intersection: at a 0.1 m
/// baseline they cross beyond 10⁵ m.
constexpr double kMinRaySine = 1e-6;
/// A refinement step shorter than this (metres) has converged: five orders of magnitude below
/// the triangulation noise of 0.1 mm and more.
constexpr double kTwoViewConvergedStep = 1e-9;

/// Normal equations of the pixel reprojection error of both views at `p_cama` (camera a's
/// frame). False when the point is behind (or on) either camera.
bool accumulateTwoView(const StereoPairGeometry& pair, const ImagePoint& point_a,
                       const ImagePoint& point_b, const Vec3& p_cama, Mat3& normal_matrix,
                       Vec3& gradient, double& squared_residual_sum) {
  Mat23 d_pixel_d_point;
  const std::optional<Vec2> pixel_a = pair.model_a.project(p_cama, &d_pixel_d_point);
  if (!pixel_a) return false;
  const Vec2 residual_a = *pixel_a - point_a.pixel;
  normal_matrix.noalias() = d_pixel_d_point.transpose() * d_pixel_d_point;
  gradient.noalias() = d_pixel_d_point.transpose() * residual_a;
  const std::optional<Vec2> pixel_b =
      pair.model_b.project(pair.T_camb_cama * p_cama, &d_pixel_d_point);
  if (!pixel_b) return false;
  const Vec2 residual_b = *pixel_b - point_b.pixel;
  const Mat23 d_pixel_d_cama = d_pixel_d_point * pair.T_camb_cama.linear();
  normal_matrix.noalias() += d_pixel_d_cama.transpose() * d_pixel_d_cama;
  gradient.noalias() += d_pixel_d_cama.transpose() * residual_b;
  squared_residual_sum = residual_a.squaredNorm() + residual_b.squaredNorm();
  return true;
}

/// Closest point between the ray of a (through the origin of camera a's frame) and the ray of
/// b, in camera a's frame, with the depths along both rays' z (the optical axes).
bool rayMidpoint(const StereoPairGeometry& pair, const ImagePoint& point_a,
                 const ImagePoint& point_b, Vec3& p_cama, double& depth_a, double& depth_b,
                 double* reach = nullptr) {
  const Vec3 ray_a = point_a.normalized.homogeneous();
  const Vec3 ray_b = pair.R_cama_camb * point_b.normalized.homogeneous();
  const Vec3& centre_b = pair.centre_b_cama;
  const double aa = ray_a.squaredNorm();
  const double bb = ray_b.squaredNorm();
  const double ab = ray_a.dot(ray_b);
  const double ac = ray_a.dot(centre_b);
  const double bc = ray_b.dot(centre_b);
  // |ray_a × ray_b|² = aa·bb − ab², computed as the cross product to keep its precision.
  const double determinant = ray_a.cross(ray_b).squaredNorm();
  if (!(determinant > kMinRaySine * kMinRaySine * aa * bb)) return false;
  // Ray parameters s, t minimising |s·ray_a − (centre_b + t·ray_b)|²; a ray's z is 1 in its
  // own camera, so s and t are the depths.
  depth_a = (bb * ac - ab * bc) / determinant;
  depth_b = (ab * ac - aa * bc) / determinant;
  p_cama = 0.5 * (depth_a * ray_a + centre_b + depth_b * ray_b);
  if (reach != nullptr) {
    // The exact point reprojects no worse than the point of the gap segment that splits the gap
    // by depth; so it lies within ρ = gap · (its depth / the smaller depth) of each ray, and two
    // rays crossing at angle θ keep points within ρ_a and ρ_b of both inside (ρ_a + ρ_b) / sin θ
    // of their closest points (to first order in the gap).
    const double gap = (depth_a * ray_a - centre_b - depth_b * ray_b).norm();
    const double nearer = std::min(depth_a, depth_b);
    const double sine = std::sqrt(determinant / (aa * bb));
    *reach = 0.5 * gap + gap * (depth_a + depth_b) / (nearer * sine);
  }
  return p_cama.allFinite();
}

/// Gauss-Newton refinement of a pairing from its rays' midpoint `p_cama` (camera a's frame);
/// the point in the world frame.
std::optional<Vec3> refineFromMidpoint(const StereoPairGeometry& pair, const ImagePoint& point_a,
                                       const ImagePoint& point_b, Vec3 p_cama,
                                       double* reprojection_rms_px) {
  Mat3 normal_matrix;
  Vec3 gradient;
  double squared_residual_sum = 0.0;
  for (int step_count = 0; step_count < kTwoViewRefineSteps; ++step_count) {
    if (!accumulateTwoView(pair, point_a, point_b, p_cama, normal_matrix, gradient,
                           squared_residual_sum)) {
      return std::nullopt;
    }
    Vec3 step;
    if (!gaussNewtonStep(normal_matrix, gradient, step)) return std::nullopt;
    p_cama += step;
    // The squared residual after the step, from the Gauss-Newton model (|r + J s|² = |r|² + gᵀs
    // when N s = −g) instead of projecting both views again: the last step is micrometres, so
    // the model's error is of the order of 10⁻⁹ px.
    squared_residual_sum = std::max(0.0, squared_residual_sum + gradient.dot(step));
    if (step.norm() < kTwoViewConvergedStep) break;
  }
  // In front of both cameras as CameraModel::project() has it (z > 1 mm), which the last step
  // could in principle undo.
  constexpr double kMinDepth = 1e-3;
  if (!(p_cama.z() > kMinDepth) || !((pair.T_camb_cama * p_cama).z() > kMinDepth)) return std::nullopt;
  const Vec3 p_world = pair.T_world_cama * p_cama;
  if (!p_world.allFinite() || !std::isfinite(squared_residual_sum)) return std::nullopt;
  if (reprojection_rms_px != nullptr) *reprojection_rms_px = std::sqrt(0.5 * squared_residual_sum);
  return p_world;
}

/// The rays' midpoint (camera a's frame) of a pairing of finite points whose depths along both
/// rays lie in [lowest_depth, highest_depth]; with rayMidpoint's `reach` when asked for.
std::optional<Vec3> midpointInDepth(const StereoPairGeometry& pair, const ImagePoint& point_a,
                                    const ImagePoint& point_b, double lowest_depth,
                                    double highest_depth, double* reach = nullptr) {
  if (!pair.valid || !point_a.normalized.allFinite() || !point_a.pixel.allFinite() ||
      !point_b.normalized.allFinite() || !point_b.pixel.allFinite()) {
    return std::nullopt;
  }
  Vec3 p_cama;
  double depth_a = 0.0;
  double depth_b = 0.0;
  if (!rayMidpoint(pair, point_a, point_b, p_cama, depth_a, depth_b, reach)) return std::nullopt;
  if (!(depth_a >= lowest_depth && depth_a <= highest_depth && depth_b >= lowest_depth &&
        depth_b <= highest_depth)) {
    return std::nullopt;
  }
  return p_cama;
}

/// triangulateTwoView; when `depth_a`/`depth_b` limits are given, pairs whose ray midpoint is
/// far outside them are dropped before any refinement (the caller re-checks the final point).
std::optional<Vec3> triangulatePair(const StereoPairGeometry& pair, const ImagePoint& point_a,
                                    const ImagePoint& point_b, double lowest_depth,
                                    double highest_depth, double* reprojection_rms_px) {
  const std::optional<Vec3> p_cama = midpointInDepth(pair, point_a, point_b, lowest_depth, highest_depth);
  if (!p_cama) return std::nullopt;
  return refineFromMidpoint(pair, point_a, point_b, *p_cama, reprojection_rms_px);
}

/// The midpoint's depth may differ from the refined point's; pairs are dropped early only when
/// the midpoint is this far outside the depth range (as a factor), which the refinement of a
/// pair inside the band never bridges.
constexpr double kEarlyDepthFactor = 2.0;

}  // namespace

std::optional<Vec3> triangulateTwoView(const StereoPairGeometry& pair, const ImagePoint& point_a,
                                       const ImagePoint& point_b, double* reprojection_rms_px) {
  // Points behind a camera fail in the refinement's projection; nothing is dropped early.
  constexpr double kUnbounded = std::numeric_limits<double>::infinity();
  return triangulatePair(pair, point_a, point_b, -kUnbounded, kUnbounded, reprojection_rms_px);
}

namespace {

/// The bucketing only has to be conservative: these widen every bound far beyond the rounding
/// of the quantities compared (relative 1e-15), so no pair the exact test accepts is missed.
constexpr double kToleranceSlack = 1.0 + 1e-6;
constexpr double kAngleSlack = 1e-9;
/// A ray of a this close (relative) to the baseline has no defined epipolar plane; it is tested
/// against every point of b, as before.
constexpr double kMinPerpendicularFraction = 1e-9;
/// A point of b whose band reaches planes this far (the sine of the angle) from its own is
/// entered into every bucket: it lies close to the baseline axis, where the bounds are wide.
/// Up to there asin(s) ≤ kAsinBound·s (asin(s)/s grows with s; asin(0.5) = π/6).
constexpr double kMaxBucketedSine = 0.5;
constexpr double kAsinBound = 1.0472;
constexpr int kMinBuckets = 16;
constexpr int kMaxBuckets = 1024;

/// Position in [0, 2) of the epipolar plane through the baseline and `direction` (camera b's
/// frame) in the pencil of planes: a monotone function of the plane's angle θ ∈ [0, π) about the
/// baseline in the basis (u, v) perpendicular to it, 1 − cos θ / (|cos θ| + sin θ), which needs
/// no trigonometric call. Unlike the epipole's image position it stays defined for a rectified
/// (parallel) rig. `pu`, `pv` are the direction's components along u and v.
Lanes pencilPosition(Lanes pu, Lanes pv) {
  // A plane is a direction modulo its sign: take the one in the upper half-plane.
  const LaneMask flip = (pv < 0.0) | ((pv == 0.0) & (pu < 0.0));
  pu = laneSelect(flip, -pu, pu);
  pv = laneSelect(flip, -pv, pv);
  return 1.0 - pu / (laneSelect(pu < 0.0, -pu, pu) + pv);
}

/// Bucket of a pencil position: buckets split [0, 2) evenly.
int pencilBucket(double position, int buckets) {
  const int bucket = static_cast<int>(position * (0.5 * buckets));
  return std::clamp(bucket, 0, buckets - 1);
}

/// Added to rayMidpoint's first-order reach, metres; pairings whose reach exceeds the largest
/// are always in focus (their midpoint says too little: rays nearly parallel, a wide band).
constexpr double kFocusReachMargin = 1e-4;
constexpr double kLargestJudgedReach = 0.01;

/// The normalised coordinates of the points indices[first …] into lanes; a short last group
/// repeats its last point. Inlined: through a call the lanes would be filled in memory and read
/// back as a whole, a store-to-load stall that cost more than the lanes gain.
[[gnu::always_inline]] inline void gatherLanes(std::span<const ImagePoint> points,
                                               const std::vector<int>& indices, size_t first,
                                               Lanes& x, Lanes& y) {
  for (size_t lane = 0; lane < kLaneCount; ++lane) {
    const auto index = static_cast<size_t>(indices[std::min(first + lane, indices.size() - 1)]);
    x[lane] = points[index].normalized.x();
    y[lane] = points[index].normalized.y();
  }
}

/// For the points of b listed in bucketed_b, at their positions there: the pixel Jacobian, the
/// pencil position shifted by one turn (+2) and its reach (kAsinBound · the sine bound), and
/// whether the point is bucketed at all (defined plane, sine ≤ kMaxBucketedSine) — the bounds
/// findCandidates explains.
void pencilBoundsOfB(const StereoPairGeometry& pair, std::span<const ImagePoint> points_b,
                     double band_px, StereoScratch& scratch) {
  const CameraIntrinsics& intrinsics = pair.model_b.intrinsics();
  const Vec3& u = pair.pencil_u;
  const Vec3& v = pair.pencil_v;
  const std::vector<int>& indices = scratch.bucketed_b;
  const double band = band_px * kToleranceSlack;
  for (size_t first = 0; first < indices.size(); first += kLaneCount) {
    Lanes x{};
    Lanes y{};
    gatherLanes(points_b, indices, first, x, y);
    const DistortionAt<Lanes> d = distortionAt(intrinsics.distortion, x, y);
    const Lanes j00 = d.d_x_d_x * intrinsics.fx_px;
    const Lanes j01 = d.d_x_d_y * intrinsics.fx_px;
    const Lanes j10 = d.d_y_d_x * intrinsics.fy_px;
    const Lanes j11 = d.d_y_d_y * intrinsics.fy_px;
    const Lanes pu = x * u.x() + y * u.y() + u.z();
    const Lanes pv = x * v.x() + y * v.y() + v.z();
    const Lanes perpendicular_squared = pu * pu + pv * pv;
    const Lanes direction_squared = x * x + y * y + 1.0;
    const Lanes determinant = j00 * j11 - j10 * j01;
    const Lanes determinant_squared = determinant * determinant;
    // σ_max² of J, then band_px / (σ_min(J)·r) with σ_min = |det J| / σ_max: a lower bound of
    // the pixel distance distanceFromLinePx reports is σ_min times the normalised distance.
    const Lanes frobenius_squared = j00 * j00 + j10 * j10 + j01 * j01 + j11 * j11;
    const Lanes discriminant = frobenius_squared * frobenius_squared - 4.0 * determinant_squared;
    const Lanes largest_squared =
        0.5 * (frobenius_squared + laneSqrt(laneSelect(discriminant > 0.0, discriminant, Lanes{})));
    const Lanes sine = laneSqrt(band * band * largest_squared /
                                (perpendicular_squared * determinant_squared)) +
                       kAngleSlack;
    const LaneMask bucketable =
        (determinant_squared > 0.0) &
        (perpendicular_squared >
         kMinPerpendicularFraction * kMinPerpendicularFraction * direction_squared) &
        (sine <= kMaxBucketedSine);
    const Lanes position = pencilPosition(pu, pv) + 2.0;
    for (size_t lane = 0; lane < kLaneCount && first + lane < indices.size(); ++lane) {
      const size_t j = first + lane;
      scratch.pixel_jacobian_b[j] << j00[lane], j01[lane], j10[lane], j11[lane];
      scratch.pencil_position_b[j] = position[lane];
      scratch.pencil_reach_b[j] = kAsinBound * sine[lane];
      scratch.bucketable_b[j] = bucketable[lane] != 0 ? 1 : 0;
    }
  }
}

/// For the points of a listed in searched_a, at their positions there: the epipolar line in b
/// (as epipolarLine, bit for bit) and the pencil bucket of its plane, or kTestEveryPoint for a
/// ray along the baseline, or kNoLine where the line is undefined.
constexpr int kTestEveryPoint = -1;
constexpr int kNoLine = -2;

void pencilBucketsOfA(const StereoPairGeometry& pair, std::span<const ImagePoint> points_a,
                      int buckets, StereoScratch& scratch) {
  const Mat3& essential = pair.essential_ab;
  const Mat3 R_camb_cama = pair.T_camb_cama.linear();
  // The ray of a in b's frame, dotted with the pencil basis: R·(x, y, 1) · u = (Rᵀu) · (x, y, 1).
  const Vec3 u = R_camb_cama.transpose() * pair.pencil_u;
  const Vec3 v = R_camb_cama.transpose() * pair.pencil_v;
  const std::vector<int>& indices = scratch.searched_a;
  for (size_t first = 0; first < indices.size(); first += kLaneCount) {
    Lanes x{};
    Lanes y{};
    gatherLanes(points_a, indices, first, x, y);
    Lanes l0, l1, l2, normal_squared;
    epipolarLineAt(essential, x, y, l0, l1, l2, normal_squared);
    const Lanes pu = x * u.x() + y * u.y() + u.z();
    const Lanes pv = x * v.x() + y * v.y() + v.z();
    const LaneMask along_baseline =
        ~(pu * pu + pv * pv > kMinPerpendicularFraction * kMinPerpendicularFraction * (x * x + y * y + 1.0));
    const Lanes position = pencilPosition(pu, pv);
    for (size_t lane = 0; lane < kLaneCount && first + lane < indices.size(); ++lane) {
      const size_t i = first + lane;
      scratch.line_a[i] = Vec3(l0[lane], l1[lane], l2[lane]);
      scratch.bucket_a[i] = !(normal_squared[lane] > 0.0) ? kNoLine
                            : along_baseline[lane] != 0 ? kTestEveryPoint
                                                        : pencilBucket(position[lane], buckets);
    }
  }
}

/// Orders `judged` by x up to one cell of a counting sort into `judged_by_x` (linear in the count,
/// where a comparison sort of ~100 midpoints cost more than the sweep itself); the cell width.
double orderByX(StereoScratch& scratch, double lowest_x, double highest_x) {
  const auto& judged = scratch.judged;
  const auto cells = static_cast<int>(4 * judged.size());
  const double extent = highest_x - lowest_x;
  double scale = static_cast<double>(cells) / extent;
  // One cell for equal (or absurdly spread) x: the sweep then compares more pairs, never fewer.
  if (!(extent > 0.0) || !std::isfinite(scale)) scale = 0.0;
  scratch.cell_start.assign(static_cast<size_t>(cells) + 1, 0);
  scratch.cell_of.resize(judged.size());
  for (size_t k = 0; k < judged.size(); ++k) {
    const int cell = std::min(static_cast<int>((judged[k].x - lowest_x) * scale), cells - 1);
    scratch.cell_of[k] = cell;
    ++scratch.cell_start[static_cast<size_t>(cell) + 1];
  }
  for (int c = 0; c < cells; ++c) scratch.cell_start[static_cast<size_t>(c) + 1] += scratch.cell_start[static_cast<size_t>(c)];
  scratch.judged_by_x.resize(judged.size());
  for (size_t k = 0; k < judged.size(); ++k) {
    scratch.judged_by_x[static_cast<size_t>(scratch.cell_start[static_cast<size_t>(scratch.cell_of[k])]++)] = judged[k];
  }
  return scale > 0.0 ? extent / cells : extent;
}

/// Marks the pending pairings in focus (CandidateFocus), judged on their midpoints with each
/// tolerance widened by the reach of the pairings involved. A sweep over the midpoints ordered by
/// x: a pair of pairings farther apart in x than the longest link (widened) is never a link.
void markInFocus(const CandidateFocus& focus, StereoScratch& scratch) {
  const auto count = scratch.pending.size();
  scratch.in_focus.assign(count, 0);
  if (count == 0) return;
  double longest_link = 0.0;
  double shortest_link = std::numeric_limits<double>::infinity();
  for (const double length : focus.link_lengths) {
    longest_link = std::max(longest_link, length);
    shortest_link = std::min(shortest_link, length);
  }
  // Pairings whose reach is too large to judge are in focus; the others go into the sweep.
  double largest_reach = 0.0;
  double lowest_x = std::numeric_limits<double>::infinity();
  double highest_x = -lowest_x;
  scratch.judged.clear();
  for (size_t k = 0; k < count; ++k) {
    const StereoScratch::Pending& p = scratch.pending[k];
    if (p.reach <= kLargestJudgedReach) {
      largest_reach = std::max(largest_reach, p.reach);
      const Vec3& m = p.midpoint_world;
      lowest_x = std::min(lowest_x, m.x());
      highest_x = std::max(highest_x, m.x());
      scratch.judged.push_back({m.x(), m.y(), m.z(), p.reach, static_cast<int>(k)});
    } else {
      scratch.in_focus[k] = 1;
    }
  }
  const auto atALinkLength = [&](const StereoScratch::Pending& x, const StereoScratch::Pending& y) {
    const double distance = (x.midpoint_world - y.midpoint_world).norm();
    const double tolerance = focus.length_tolerance + x.reach + y.reach;
    return std::any_of(focus.link_lengths.begin(), focus.link_lengths.end(),
                       [&](double length) { return std::abs(distance - length) <= tolerance; });
  };
  // Judged pairings among themselves: a sweep over x, which pairs farther apart than the
  // longest link (widened) never reach; the order's cell widens it once more.
  const auto& by_x = scratch.judged_by_x;
  const size_t judged = scratch.judged.size();
  const double window = longest_link + focus.length_tolerance + 2.0 * largest_reach +
                        (judged > 0 ? orderByX(scratch, lowest_x, highest_x) : 0.0);
  // Pairs whose squared distance rules every link out skip the exact test (its square root).
  // The slack keeps the rejection far outside the rounding of either computation.
  constexpr double kRejectionSlack = 1e-9;
  for (size_t first = 0; first < judged; ++first) {
    const StereoScratch::JudgedMidpoint& p = by_x[first];
    for (size_t second = first + 1; second < judged && by_x[second].x - p.x <= window; ++second) {
      const StereoScratch::JudgedMidpoint& q = by_x[second];
      const double tolerance = focus.length_tolerance + p.reach + q.reach;
      const double farthest = (longest_link + tolerance) * (1.0 + kRejectionSlack);
      const double dy = q.y - p.y;
      const double dz = q.z - p.z;
      if (std::abs(dy) > farthest || std::abs(dz) > farthest) continue;
      const double dx = q.x - p.x;
      const double squared = dx * dx + dy * dy + dz * dz;
      const double nearest = (shortest_link - tolerance) * (1.0 - kRejectionSlack);
      if (squared > farthest * farthest || (nearest > 0.0 && squared < nearest * nearest)) continue;
      const auto x = static_cast<size_t>(p.pending);
      const auto y = static_cast<size_t>(q.pending);
      if (atALinkLength(scratch.pending[x], scratch.pending[y])) scratch.in_focus[x] = scratch.in_focus[y] = 1;
    }
  }
  // A pairing not judged (in focus itself) may be any judged one's link partner.
  for (size_t u = 0; u < count && judged < count; ++u) {
    if (scratch.pending[u].reach <= kLargestJudgedReach) continue;  // judged in the sweep
    for (size_t k = 0; k < count; ++k) {
      if (k != u && atALinkLength(scratch.pending[k], scratch.pending[u])) scratch.in_focus[k] = 1;
    }
  }
  for (size_t k = 0; k < count; ++k) {
    const StereoScratch::Pending& p = scratch.pending[k];
    for (const Vec3& predicted : focus.predicted_world) {
      if ((p.midpoint_world - predicted).norm() <= focus.prior_gate + p.reach) scratch.in_focus[k] = 1;
    }
  }
}

/// The indices below `count` whose `usable` flag is set (all of them without flags), ascending.
void usableIndices(const std::uint8_t* usable, size_t count, std::vector<int>& out) {
  out.clear();
  for (size_t k = 0; k < count; ++k) {
    if (usable == nullptr || usable[k] != 0) out.push_back(static_cast<int>(k));
  }
}

void findCandidates(const StereoPairGeometry& pair, std::span<const ImagePoint> points_a,
                    std::span<const ImagePoint> points_b, const std::uint8_t* usable_a,
                    const std::uint8_t* usable_b, const CandidateFocus* focus,
                    const EpipolarOptions& options, StereoScratch& scratch,
                    std::vector<StereoCandidate>& out) {
  out.clear();
  if (!pair.valid || points_a.empty() || points_b.empty()) return;
  const auto depth_allowed = [&](double depth) {
    return depth >= options.min_depth && depth <= options.max_depth;
  };

  // Bucket b's points: point j can be within band_px of the line of plane angle φ only if
  // |sin(φ − φ_j)| ≤ tolerance_j / r_j, r_j its distance from the baseline axis (the normalised
  // distance from the line is ≥ r_j·|sin Δφ|) and tolerance_j = band_px / (smallest pixel scale).
  const size_t count_b = points_b.size();
  // Per-point arrays of b are indexed by the position in bucketed_b (the usable points in
  // ascending order), so that the prior's few gated points sit in a few cache lines. With prior
  // gating, only those are bucketed: as many buckets as they need.
  usableIndices(usable_b, count_b, scratch.bucketed_b);
  const int buckets =
      std::clamp(static_cast<int>(4 * scratch.bucketed_b.size()), kMinBuckets, kMaxBuckets);
  const size_t bucketed_count = scratch.bucketed_b.size();
  scratch.first_bucket.resize(bucketed_count);
  scratch.bucket_span.resize(bucketed_count);
  scratch.pixel_jacobian_b.resize(bucketed_count);
  scratch.pencil_position_b.resize(bucketed_count);
  scratch.pencil_reach_b.resize(bucketed_count);
  scratch.bucketable_b.resize(bucketed_count);
  scratch.bucket_start.assign(static_cast<size_t>(buckets) + 1, 0);
  pencilBoundsOfB(pair, points_b, options.band_px, scratch);
  for (size_t j = 0; j < bucketed_count; ++j) {
    int first = 0;
    int span = buckets;  // unless it is narrower: every bucket
    if (scratch.bucketable_b[j] != 0) {
      // The planes within angle asin(sine) ≤ kAsinBound·sine of the point's; the pencil
      // position moves at most as fast as the angle. Shifted by one turn (2) so that the
      // truncation to a bucket is a floor.
      const double reach = scratch.pencil_reach_b[j];
      const double position = scratch.pencil_position_b[j];
      const double half_buckets = 0.5 * buckets;
      const int low_bucket = static_cast<int>((position - reach) * half_buckets) - buckets;
      const int high_bucket = static_cast<int>((position + reach) * half_buckets) - buckets;
      const int width = high_bucket - low_bucket + 1;
      if (width < buckets) {
        first = low_bucket < 0 ? low_bucket + buckets : low_bucket;
        span = width;
      }
    }
    scratch.first_bucket[j] = first;
    scratch.bucket_span[j] = span;
  }
  // Counted after the loop above, whose points are independent of each other (their square
  // roots and divisions overlap), not inside it.
  for (size_t j = 0; j < bucketed_count; ++j) {
    for (int k = 0, bucket = scratch.first_bucket[j]; k < scratch.bucket_span[j];
         ++k, bucket = bucket + 1 == buckets ? 0 : bucket + 1) {
      ++scratch.bucket_start[static_cast<size_t>(bucket) + 1];
    }
  }
  for (int k = 0; k < buckets; ++k) {
    scratch.bucket_start[static_cast<size_t>(k) + 1] += scratch.bucket_start[static_cast<size_t>(k)];
  }
  scratch.bucket_points.resize(static_cast<size_t>(scratch.bucket_start.back()));
  // Filling in ascending j keeps every bucket sorted: the candidates come out in the same order
  // as from the loop over all pairs. Buckets hold positions in bucketed_b.
  for (size_t j = 0; j < bucketed_count; ++j) {
    for (int k = 0, bucket = scratch.first_bucket[j]; k < scratch.bucket_span[j];
         ++k, bucket = bucket + 1 == buckets ? 0 : bucket + 1) {
      scratch.bucket_points[static_cast<size_t>(scratch.bucket_start[static_cast<size_t>(bucket)]++)] =
          static_cast<int>(j);
    }
  }
  // The fill advanced each start to the next bucket's: shift back.
  for (int k = buckets; k > 0; --k) {
    scratch.bucket_start[static_cast<size_t>(k)] = scratch.bucket_start[static_cast<size_t>(k) - 1];
  }
  scratch.bucket_start[0] = 0;

  const double lowest_depth = options.min_depth / kEarlyDepthFactor;
  const double highest_depth = options.max_depth * kEarlyDepthFactor;
  // A refined point is a candidate when it reprojects within max_reprojection_px and lies in
  // the depth range of both cameras.
  const auto keep = [&](size_t i, size_t j, double distance_px, const std::optional<Vec3>& p_world, double rms_px) {
    if (!p_world || !(rms_px <= options.max_reprojection_px)) return;
    if (!depth_allowed(cameraDepth(pair.T_cama_world, *p_world)) ||
        !depth_allowed(cameraDepth(pair.T_camb_world, *p_world))) {
      return;
    }
    out.push_back({pair.camera_a, pair.camera_b, static_cast<int>(i), static_cast<int>(j),
                   *p_world, distance_px, rms_px});
  };
  const auto triangulateInto = [&](size_t i, size_t j, double distance_px) {
    double rms_px = 0.0;
    const std::optional<Vec3> p_world =
        triangulatePair(pair, points_a[i], points_b[j], lowest_depth, highest_depth, &rms_px);
    keep(i, j, distance_px, p_world, rms_px);
  };
  usableIndices(usable_a, points_a.size(), scratch.searched_a);
  scratch.line_a.resize(scratch.searched_a.size());
  scratch.bucket_a.resize(scratch.searched_a.size());
  pencilBucketsOfA(pair, points_a, buckets, scratch);
  scratch.pending.clear();
  // Point i of a (its line the searched one's) against the bucketed point of b at `bucketed`.
  const auto test = [&](size_t i, const Vec3& line, size_t bucketed) {
    const auto j = static_cast<size_t>(scratch.bucketed_b[bucketed]);
    const std::optional<double> distance_px =
        distanceFromLinePx(line, scratch.pixel_jacobian_b[bucketed], points_b[j]);
    if (!distance_px || *distance_px > options.band_px) return;
    if (focus == nullptr) {
      triangulateInto(i, j, *distance_px);
      return;
    }
    double reach = 0.0;
    const std::optional<Vec3> p_cama =
        midpointInDepth(pair, points_a[i], points_b[j], lowest_depth, highest_depth, &reach);
    if (!p_cama) return;
    scratch.pending.push_back({static_cast<int>(i), static_cast<int>(j), *distance_px, *p_cama,
                               pair.T_world_cama * *p_cama, reach + kFocusReachMargin});
  };
  for (size_t searched = 0; searched < scratch.searched_a.size(); ++searched) {
    const auto i = static_cast<size_t>(scratch.searched_a[searched]);
    const Vec3& line = scratch.line_a[searched];
    const int bucket = scratch.bucket_a[searched];
    if (bucket == kNoLine) continue;
    if (bucket == kTestEveryPoint) {
      for (size_t bucketed = 0; bucketed < bucketed_count; ++bucketed) test(i, line, bucketed);
      continue;
    }
    const auto b = static_cast<size_t>(bucket);
    for (int k = scratch.bucket_start[b]; k < scratch.bucket_start[b + 1]; ++k) {
      test(i, line, static_cast<size_t>(scratch.bucket_points[static_cast<size_t>(k)]));
    }
  }
  if (focus == nullptr) return;
  markInFocus(*focus, scratch);
  for (size_t k = 0; k < scratch.pending.size(); ++k) {
    if (scratch.in_focus[k] == 0) continue;
    const StereoScratch::Pending& p = scratch.pending[k];
    const auto i = static_cast<size_t>(p.blob_a);
    const auto j = static_cast<size_t>(p.blob_b);
    double rms_px = 0.0;
    // From the midpoint holdBack kept (midpointInDepth, as in triangulatePair): the same point
    // as triangulateInto, bit for bit.
    const std::optional<Vec3> p_world = refineFromMidpoint(pair, points_a[i], points_b[j], p.midpoint_cama, &rms_px);
    keep(i, j, p.epipolar_distance_px, p_world, rms_px);
  }
}

/// Marks the points within gate_px of one of `predicted` pixels. The predicted markers of one
/// glove are close together in the image: most clutter is outside their bounding box (widened
/// by the gate), which costs four comparisons instead of one distance per marker.
void gatePoints(std::span<const ImagePoint> points, std::span<const Vec2> predicted,
                double gate_px, std::vector<std::uint8_t>& usable) {
  usable.assign(points.size(), 0);
  if (predicted.empty()) return;
  Vec2 low = predicted.front();
  Vec2 high = predicted.front();
  for (const Vec2& pixel : predicted) {
    low = low.cwiseMin(pixel);
    high = high.cwiseMax(pixel);
  }
  low.array() -= gate_px;
  high.array() += gate_px;
  const double gate_squared = gate_px * gate_px;
  for (size_t i = 0; i < points.size(); ++i) {
    const Vec2& point = points[i].pixel;
    if (!(point.x() >= low.x() && point.x() <= high.x() && point.y() >= low.y() &&
          point.y() <= high.y())) {
      continue;
    }
    for (const Vec2& pixel : predicted) {
      if ((point - pixel).squaredNorm() <= gate_squared) {
        usable[i] = 1;
        break;
      }
    }
  }
}

void projectPredicted(const CameraModel& model, const Pose3& T_cam_world,
                      std::span<const Vec3> predicted_world, std::vector<Vec2>& out) {
  out.clear();
  for (const Vec3& p : predicted_world) {
    const std::optional<Vec2> pixel = model.project(T_cam_world * p);
    if (pixel && pixel->allFinite()) out.push_back(*pixel);
  }
}

}  // namespace

void findStereoCandidates(const StereoPairGeometry& pair, std::span<const ImagePoint> points_a,
                          std::span<const ImagePoint> points_b, const EpipolarOptions& options,
                          StereoScratch& scratch, std::vector<StereoCandidate>& out) {
  findCandidates(pair, points_a, points_b, nullptr, nullptr, nullptr, options, scratch, out);
}

void findStereoCandidates(const StereoPairGeometry& pair, std::span<const ImagePoint> points_a,
                          std::span<const ImagePoint> points_b, const EpipolarOptions& options,
                          const CandidateFocus& focus, StereoScratch& scratch,
                          std::vector<StereoCandidate>& out) {
  findCandidates(pair, points_a, points_b, nullptr, nullptr, &focus, options, scratch, out);
}

void findStereoCandidates(const Rig& rig, CameraIndex a, CameraIndex b,
                          std::span<const ImagePoint> points_a, std::span<const ImagePoint> points_b,
                          const EpipolarOptions& options, StereoScratch& scratch,
                          std::vector<StereoCandidate>& out) {
  findCandidates(StereoPairGeometry(rig, a, b), points_a, points_b, nullptr, nullptr, nullptr,
                 options, scratch, out);
}

void findStereoCandidates(const Rig& rig, CameraIndex a, CameraIndex b,
                          std::span<const ImagePoint> points_a, std::span<const ImagePoint> points_b,
                          const EpipolarOptions& options, std::vector<StereoCandidate>& out) {
  thread_local StereoScratch scratch;
  findStereoCandidates(rig, a, b, points_a, points_b, options, scratch, out);
}

void findStereoCandidatesNearPrior(const StereoPairGeometry& pair,
                                   std::span<const ImagePoint> points_a,
                                   std::span<const ImagePoint> points_b,
                                   std::span<const Vec3> predicted_world, double gate_px,
                                   const EpipolarOptions& options, StereoScratch& scratch,
                                   std::vector<StereoCandidate>& out) {
  out.clear();
  if (!pair.valid) return;
  projectPredicted(pair.model_a, pair.T_cama_world, predicted_world, scratch.predicted_a);
  projectPredicted(pair.model_b, pair.T_camb_world, predicted_world, scratch.predicted_b);
  gatePoints(points_a, scratch.predicted_a, gate_px, scratch.usable_a);
  gatePoints(points_b, scratch.predicted_b, gate_px, scratch.usable_b);
  findCandidates(pair, points_a, points_b, scratch.usable_a.data(), scratch.usable_b.data(),
                 nullptr, options, scratch, out);
}

void findStereoCandidatesNearPrior(const Rig& rig, CameraIndex a, CameraIndex b,
                                   std::span<const ImagePoint> points_a,
                                   std::span<const ImagePoint> points_b,
                                   std::span<const Vec3> predicted_world, double gate_px,
                                   const EpipolarOptions& options, StereoScratch& scratch,
                                   std::vector<StereoCandidate>& out) {
  findStereoCandidatesNearPrior(StereoPairGeometry(rig, a, b), points_a, points_b,
                                predicted_world, gate_px, options, scratch, out);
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
    Vec3 step;
    if (!gaussNewtonStep(normal_matrix, gradient, step)) return std::nullopt;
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
