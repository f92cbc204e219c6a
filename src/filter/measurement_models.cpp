#include "fingertrack/filter/measurement_models.hpp"

#include <cmath>

namespace fingertrack {
namespace {

struct Chain {
  Mat3 rotation;
  MarkerSet markers;
  /// The flexion axis R · z in the world frame.
  Vec3 axis;
};

Chain chainOf(const GloveModel& glove, const FilterState& x) {
  const ChainPose pose = chainPose(x);
  return {pose.T_world_base.linear(), markerPositions(glove, pose),
          pose.T_world_base.linear().col(2)};
}

// A point w rigidly attached to the chain: ∂w/∂p0 = I; the right perturbation R Exp(δθ) moves
// R b by R (δθ × b), so ∂w/∂δθ = −[w − p0]× R; flexion about the world axis n through p1 (α)
// and p2 (β) moves it by n × (w − p1) and n × (w − p2) when the point is distal of that joint.
PointPrediction pointOnChain(const Chain& chain, const Vec3& w, bool after_alpha, bool after_beta) {
  using I = StateIndex;
  PointPrediction out;
  out.z = w;
  out.H.block<3, 3>(0, I::kPosition).setIdentity();
  out.H.block<3, 3>(0, I::kOrientation) = -so3::skew(w - chain.markers[0]) * chain.rotation;
  if (after_alpha) out.H.col(I::kAlpha) = chain.axis.cross(w - chain.markers[1]);
  if (after_beta) out.H.col(I::kBeta) = chain.axis.cross(w - chain.markers[2]);
  return out;
}

}  // namespace

std::array<PointPrediction, kMarkerCount> predictMarkers(const GloveModel& glove,
                                                         const FilterState& x) noexcept {
  const Chain chain = chainOf(glove, x);
  std::array<PointPrediction, kMarkerCount> out;
  for (int i = 0; i < kMarkerCount; ++i) {
    out[static_cast<size_t>(i)] = pointOnChain(chain, chain.markers[static_cast<size_t>(i)], i >= 2, i >= 3);
  }
  return out;
}

PointPrediction predictTipPosition(const GloveModel& glove, const FilterState& x) noexcept {
  const ChainPose pose = chainPose(x);
  return predictTipPosition(pose, markerPositions(glove, pose), tipPose(glove, pose).translation());
}

PointPrediction predictTipPosition(const ChainPose& pose, const MarkerSet& markers,
                                   const Vec3& tip) noexcept {
  const Mat3& rotation = pose.T_world_base.linear();
  return pointOnChain(Chain{rotation, markers, rotation.col(2)}, tip, true, true);
}

std::optional<PixelPrediction> predictPixel(const Rig& rig, CameraIndex camera,
                                            const PointPrediction& point) noexcept {
  if (camera < 0 || camera >= rig.cameraCount()) return std::nullopt;
  Mat23 d_pixel_d_world;
  const std::optional<Vec2> pixel = rig.project(camera, point.z, &d_pixel_d_world);
  if (!pixel || !pixel->allFinite()) return std::nullopt;
  PixelPrediction out;
  out.z = *pixel;
  out.H = d_pixel_d_world * point.H;
  return out;
}

ScalarPrediction predictJointConstraint(const FilterState& x, double ratio) noexcept {
  ScalarPrediction out;
  out.z(0) = x.beta - ratio * x.alpha;
  out.H(0, StateIndex::kAlpha) = -ratio;
  out.H(0, StateIndex::kBeta) = 1.0;
  return out;
}

}  // namespace fingertrack
