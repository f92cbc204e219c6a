#pragma once
// Measurement models of the finger filter (docs/filter.md, "Measurement models"). Each returns the
// predicted measurement and its Jacobian with respect to the error state, given the nominal state;
// none of them knows about gating or the update.
#include <array>
#include <optional>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/filter/state.hpp"
#include "fingertrack/model/glove.hpp"

namespace fingertrack {

template <int Rows>
struct MeasurementPrediction {
  Eigen::Matrix<double, Rows, 1> z = Eigen::Matrix<double, Rows, 1>::Zero();
  Eigen::Matrix<double, Rows, kStateDim> H = Eigen::Matrix<double, Rows, kStateDim>::Zero();
};

using PointPrediction = MeasurementPrediction<3>;
using PixelPrediction = MeasurementPrediction<2>;
using ScalarPrediction = MeasurementPrediction<1>;

/// World positions of the four markers (paper, equations 11–14) with their Jacobians.
std::array<PointPrediction, kMarkerCount> predictMarkers(const GloveModel& glove,
                                                         const FilterState& x) noexcept;

/// Fingertip hot spot position (tipPose() of the glove) with its Jacobian.
PointPrediction predictTipPosition(const GloveModel& glove, const FilterState& x) noexcept;
/// The same from the chain pose, its markerPositions() and its tip position, when the caller has
/// them already (markerPositions() is the cost of this function).
PointPrediction predictTipPosition(const ChainPose& pose, const MarkerSet& markers,
                                   const Vec3& tip) noexcept;

/// Pixel of a predicted world point in camera `camera` (Rig::project, chained with the point's
/// Jacobian). nullopt when the point is behind the camera or the index is not in the rig.
std::optional<PixelPrediction> predictPixel(const Rig& rig, CameraIndex camera,
                                            const PointPrediction& point) noexcept;

/// The biological constraint as a pseudo-measurement: z = β − ratio · α, observed as 0.
ScalarPrediction predictJointConstraint(const FilterState& x, double ratio) noexcept;

}  // namespace fingertrack
