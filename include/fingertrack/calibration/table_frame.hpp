#pragma once
// The table frame (docs/calibration.md, "Table frame"): the marker placed on the table at the
// origin, then on the +x axis, then on the +y axis, three short captures. The world frame is
// then x towards the +x spot, z up (away from the table, towards the cameras), y = z × x, the
// origin on the table top under the first spot, so that AR content and the chess board register
// to the table. It is written as T_world_cam0 into the calibration file.
#include <optional>
#include <span>
#include <string>

#include "fingertrack/calibration/points_file.hpp"
#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack::calibration {

struct TableFrameOptions {
  /// Height of the marker's centre above the table top when it rests there (its radius for a
  /// ball lying on the table), metres.
  double marker_height_m = 0.0;
  /// The +x and +y spots must be at least this far from the origin, metres.
  double min_axis_m = 0.05;
  /// The angle between the two axes must be within this of 90°, degrees.
  double max_skew_deg = 30.0;
  /// Fewest triangulated samples per spot.
  int min_samples = 5;

  Violations validate() const;
};

/// One sample triangulated with the rig (world frame); nullopt for degenerate geometry.
std::optional<Vec3> triangulateSample(const Rig& rig, const PointSample& sample);

/// The marker's position in the rig's world frame: the median of the samples' triangulations
/// (robust to a few mismatched frames). Throws InputError(source, …) with fewer than
/// min_samples samples that triangulate.
Vec3 restingMarkerPosition(const Rig& rig, std::span<const PointSample> samples,
                           const TableFrameOptions& options, const std::string& source);

/// T_world_cam0 of the table frame from the three spots given in the rig's current world frame
/// (camera 0 for a fresh self-calibration). Throws InputError(source, …) when the spots are too
/// close, far from perpendicular, or the cameras would end up below the table (+x and +y
/// swapped). The rig must be metric (a baseline) for marker_height_m and the tolerances to mean
/// metres.
Pose3 tableFrame(const Rig& rig, const Vec3& origin, const Vec3& on_x, const Vec3& on_y,
                 const TableFrameOptions& options, const std::string& source);

/// The rig moved into a new world frame: every camera's T_world_cam = T_world_cam0 ·
/// T_cam0_cam (camera 0's pose relative to the others is kept).
Rig withWorldFrame(const Rig& rig, const Pose3& T_world_cam0);

}  // namespace fingertrack::calibration
