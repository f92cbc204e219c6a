#pragma once
// Stereo correspondence by epipolar geometry: for every blob of camera a, every blob of camera b
// inside a band around its epipolar line is a candidate (not only the closest), triangulated and
// scored by its reprojection residual. Ambiguity is resolved later by the chain matcher.
// Everything here runs on the tracking path: no exceptions, no allocation once the output vector
// has grown, and no NaN ever leaves (a degenerate pair is dropped, not reported).
#include <cstdint>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "fingertrack/camera/rig.hpp"

namespace fingertrack {

struct EpipolarOptions {
  /// Half-width of the band around the epipolar line, in pixels of camera b.
  double band_px = 2.0;
  /// Candidates closer than min_depth to, or farther than max_depth from, either camera (depth
  /// along its optical axis) are dropped.
  double min_depth = 0.05;
  double max_depth = 5.0;
  /// Candidates whose reprojection RMS exceeds this are dropped.
  double max_reprojection_px = 2.0;

  Violations validate() const;
};

/// A blob in a camera after undistortion.
struct ImagePoint {
  /// Distorted pixel as measured.
  Vec2 pixel{0, 0};
  /// Normalised undistorted point (x/z, y/z) of the same ray.
  Vec2 normalized{0, 0};
};

/// A pairing of blob `blob_a` of camera `camera_a` with blob `blob_b` of camera `camera_b`.
/// Two candidates sharing a (camera, blob) cannot both be markers.
struct StereoCandidate {
  CameraIndex camera_a = 0;
  CameraIndex camera_b = 1;
  int blob_a = -1;
  int blob_b = -1;
  Vec3 p_world{0, 0, 0};
  /// Distance of blob b from the epipolar curve of blob a, pixels of camera b.
  double epipolar_distance_px = 0.0;
  /// sqrt(mean over the observations of the squared pixel residual norm) after refinement.
  double reprojection_rms_px = 0.0;
};

/// Undistorts pixel centroids of `camera` into `out` (resized to pixels.size()).
void undistortPoints(const CameraModel& camera, std::span<const Vec2> pixels,
                     std::vector<ImagePoint>& out);

/// Distance in pixels of camera b of `point_b` from the epipolar curve of `point_a`, to first
/// order in the distortion; `essential_ab` is Rig::essential(a, b). Returns nullopt when the
/// epipolar line is undefined (point_a at the epipole).
std::optional<double> epipolarDistancePx(const CameraModel& camera_b, const Mat3& essential_ab,
                                         const ImagePoint& point_a, const ImagePoint& point_b);

/// What candidate search and two-view triangulation need of an ordered camera pair (a, b),
/// derived from the rig once at setup instead of on every call: the inverted poses, the
/// relative pose, the essential matrix and the pencil of epipolar planes. A copy of the two
/// camera models is kept, so it stays usable after the rig it came from is gone; it does not
/// follow later changes to that rig (build a new one).
struct StereoPairGeometry {
  StereoPairGeometry() = default;
  /// `valid` is false unless a and b are distinct cameras of the rig with a baseline.
  StereoPairGeometry(const Rig& rig, CameraIndex a, CameraIndex b);

  bool valid = false;
  CameraIndex camera_a = 0;
  CameraIndex camera_b = 1;
  CameraModel model_a, model_b;
  Pose3 T_world_cama = Pose3::Identity();
  Pose3 T_cama_world = Pose3::Identity();
  Pose3 T_camb_world = Pose3::Identity();
  Pose3 T_camb_cama = Pose3::Identity();
  /// Rotation of camera b's frame into camera a's, and camera b's centre in camera a's frame.
  Mat3 R_cama_camb = Mat3::Identity();
  Vec3 centre_b_cama = Vec3::Zero();
  /// Rig::essential(a, b).
  Mat3 essential_ab = Mat3::Zero();
  /// Orthonormal basis perpendicular to the baseline, camera b's frame: an epipolar plane is
  /// its angle about the baseline in this basis.
  Vec3 pencil_u = Vec3::UnitX();
  Vec3 pencil_v = Vec3::UnitY();
};

/// Two-view triangulation for the candidate search: the midpoint of the two normalised rays
/// (closed form, in camera a's frame) refined by at most kTwoViewRefineSteps Gauss-Newton steps
/// on the pixel reprojection error. It reaches the maximum-likelihood point of triangulate()
/// to well under a micrometre (tests/stereo compares them). Returns nullopt for (near-)parallel
/// rays, a point behind either camera or an ill-conditioned refinement. Writes the
/// reprojection RMS in pixels (over the two views) if asked.
std::optional<Vec3> triangulateTwoView(const StereoPairGeometry& pair, const ImagePoint& point_a,
                                       const ImagePoint& point_b,
                                       double* reprojection_rms_px = nullptr);
inline constexpr int kTwoViewRefineSteps = 2;

/// Working memory of findStereoCandidates: once it has grown to the largest blob count seen, a
/// call allocates nothing.
struct StereoScratch {
  /// Camera b's points taking part (all, or the ones the prior gates), in ascending order; the
  /// per-point arrays of b below are indexed by the position in this list, so that the prior's
  /// few gated points sit in a few cache lines.
  std::vector<int> bucketed_b;
  /// Those points bucketed by the epipolar plane they lie in (its angle about the baseline):
  /// bucket k holds, in ascending order, the positions of every point that can be within the
  /// band of an epipolar line whose plane angle falls into bucket k. CSR: bucket k is
  /// bucket_points[bucket_start[k] .. bucket_start[k + 1]).
  std::vector<int> bucket_start;
  std::vector<int> bucket_points;
  /// Per point of b: first bucket and number of buckets it is entered into.
  std::vector<int> first_bucket, bucket_span;
  /// Per point of b: d pixel / d normalised point (computed once per point, not per pair).
  std::vector<Mat2> pixel_jacobian_b;
  /// Per point of b: its pencil position (+2), how far its band reaches in it, and whether it
  /// is bucketed at all.
  std::vector<double> pencil_position_b, pencil_reach_b;
  std::vector<std::uint8_t> bucketable_b;
  /// Camera a's points searched (all, or the gated ones), in ascending order, and for each, at
  /// its position in that list: its epipolar line in b and its pencil bucket.
  std::vector<int> searched_a;
  std::vector<Vec3> line_a;
  std::vector<int> bucket_a;
  /// Prior gating (findStereoCandidatesNearPrior): which points may take part.
  std::vector<std::uint8_t> usable_a, usable_b;
  /// Predicted markers' pixels in cameras a and b.
  std::vector<Vec2> predicted_a, predicted_b;
  /// With a CandidateFocus: the pairings inside the band before their exact triangulation.
  struct Pending {
    int blob_a = -1, blob_b = -1;
    double epipolar_distance_px = 0.0;
    /// The rays' midpoint in camera a's frame (where the refinement starts) and in the world.
    Vec3 midpoint_cama{0, 0, 0};
    Vec3 midpoint_world{0, 0, 0};
    /// How far the exact point may lie from the midpoint (an upper bound), metres.
    double reach = 0.0;
  };
  std::vector<Pending> pending;
  std::vector<std::uint8_t> in_focus;
  /// The pending pairings judged by their midpoints (world frame), ordered by x up to one cell
  /// of a counting sort (cell_start: CSR over the cells, cell_of: each judged one's cell).
  struct JudgedMidpoint {
    double x = 0.0, y = 0.0, z = 0.0;
    double reach = 0.0;
    int pending = -1;
  };
  std::vector<JudgedMidpoint> judged, judged_by_x;
  std::vector<int> cell_start, cell_of;
};

/// Where a stereo candidate must lie to be worth its exact triangulation: at about one of the
/// glove's link lengths from another candidate, or near a predicted marker. The chain matcher
/// only ever places such candidates (a chain's neighbours are link lengths apart, a lone marker
/// is identified by the prior's gate), so the others can be dropped before the Gauss-Newton
/// refinement that costs most of the candidate search in clutter.
struct CandidateFocus {
  std::span<const double> link_lengths;
  /// MatcherOptions::length_tolerance, metres.
  double length_tolerance = 0.0;
  /// Predicted markers (may be empty) and MatcherOptions::prior_gate, metres.
  std::span<const Vec3> predicted_world;
  double prior_gate = 0.0;
};

/// All candidates between cameras a and b, appended to `out` after clearing it. Blob indices
/// are positions in points_a / points_b. Order: by blob_a, then blob_b. Each pairing inside the
/// band is triangulated by triangulateTwoView and kept when its RMS and both depths pass.
/// Each point of a is tested only against the points of b in its epipolar bucket (about linear
/// in the blob count); the bucketing is conservative, so the result is exactly that of testing
/// every pair (tests/stereo keeps that brute-force reference and compares).
void findStereoCandidates(const Rig& rig, CameraIndex a, CameraIndex b,
                          std::span<const ImagePoint> points_a, std::span<const ImagePoint> points_b,
                          const EpipolarOptions& options, StereoScratch& scratch,
                          std::vector<StereoCandidate>& out);
/// As above with a scratch per thread (no allocation in steady state either).
void findStereoCandidates(const Rig& rig, CameraIndex a, CameraIndex b,
                          std::span<const ImagePoint> points_a, std::span<const ImagePoint> points_b,
                          const EpipolarOptions& options, std::vector<StereoCandidate>& out);
/// As above with the pair's geometry built once at setup (the overloads taking a Rig build it
/// on every call, about 0.3 µs). Nothing is found when `pair` is not valid.
void findStereoCandidates(const StereoPairGeometry& pair, std::span<const ImagePoint> points_a,
                          std::span<const ImagePoint> points_b, const EpipolarOptions& options,
                          StereoScratch& scratch, std::vector<StereoCandidate>& out);

/// The candidates of findStereoCandidates that can be in focus. Each pairing is judged on its
/// rays' midpoint, every tolerance widened by how far the exact point can lie from it (a bound
/// from the rays' gap, depths and angle: the exact point reprojects no worse than a point of the
/// gap; a pairing whose bound exceeds 1 cm is always kept), so every candidate whose exact point
/// is in focus is kept. Kept candidates are those of findStereoCandidates, bit for bit, in the
/// same order; only the others are never triangulated exactly.
void findStereoCandidates(const StereoPairGeometry& pair, std::span<const ImagePoint> points_a,
                          std::span<const ImagePoint> points_b, const EpipolarOptions& options,
                          const CandidateFocus& focus, StereoScratch& scratch,
                          std::vector<StereoCandidate>& out);

/// The candidates of findStereoCandidates whose two blobs both lie within `gate_px` (pixels) of
/// the reprojection of one of the predicted markers `predicted_world` in their camera; the
/// others are never triangulated. Same order; exactly the subset of the full result with both
/// blobs inside the gates. Predicted markers that do not project (behind a camera) gate nothing.
void findStereoCandidatesNearPrior(const Rig& rig, CameraIndex a, CameraIndex b,
                                   std::span<const ImagePoint> points_a,
                                   std::span<const ImagePoint> points_b,
                                   std::span<const Vec3> predicted_world, double gate_px,
                                   const EpipolarOptions& options, StereoScratch& scratch,
                                   std::vector<StereoCandidate>& out);
void findStereoCandidatesNearPrior(const StereoPairGeometry& pair,
                                   std::span<const ImagePoint> points_a,
                                   std::span<const ImagePoint> points_b,
                                   std::span<const Vec3> predicted_world, double gate_px,
                                   const EpipolarOptions& options, StereoScratch& scratch,
                                   std::vector<StereoCandidate>& out);

struct TriangulationInput {
  CameraIndex camera = 0;
  ImagePoint point;
};

/// Linear (DLT) triangulation on normalised points refined by Gauss-Newton on the reprojection
/// error in pixels (the maximum-likelihood point for isotropic pixel noise). Works for any
/// number ≥ 2 of observations. Returns nullopt for degenerate geometry: fewer than two
/// observations, (near-)parallel rays, or a point behind any of the cameras. Writes the
/// reprojection RMS in pixels if asked.
std::optional<Vec3> triangulate(const Rig& rig, std::span<const TriangulationInput> observations,
                                double* reprojection_rms_px = nullptr);

}  // namespace fingertrack
