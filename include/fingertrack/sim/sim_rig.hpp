#pragma once
// The simulated stereo rig. World = table frame: z up, table top at z = 0. Both cameras sit about
// one metre from the centre of the workspace (a 1 m² area above the table) and look down at it.
#include <array>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack::sim {

struct SimRigOptions {
  int width_px = 1280;
  int height_px = 1024;
  double hfov_deg = 60.0;
  /// k1, k2, p1, p2, k3: mild barrel distortion, like a cheap M12 lens.
  std::array<double, 5> distortion{-0.08, 0.03, 0.0, 0.0, 0.0};
  /// Principal point offset from the image centre of camera 0 (camera 1 gets the negated offset),
  /// because real lenses are never centred and a centred one hides cx/cy bugs.
  double principal_offset_x_px = 3.5;
  double principal_offset_y_px = -2.5;

  Vec3 workspace_centre{0.0, 0.0, 0.15};
  /// Distance of each camera centre from the workspace centre, metres.
  double camera_distance = 1.0;
  /// Angle between the two optical axes (converging layout).
  double separation_deg = 75.0;
  /// Elevation of the cameras above the horizontal plane through the workspace centre.
  double elevation_deg = 45.0;
  /// Azimuth (from world +x, about +z) of the direction from the workspace centre to the
  /// midpoint between the cameras. 0: the cameras face a user sitting on the −x side.
  double azimuth_deg = 0.0;

  /// Near-parallel layout (for calibration work): two cameras `near_parallel_baseline` apart,
  /// axes parallel to the converging layout's bisector, each toed in by `near_parallel_toe_in_deg`.
  bool near_parallel = false;
  double near_parallel_baseline = 0.3;
  double near_parallel_toe_in_deg = 1.0;

  Violations validate() const;
};

/// Two-camera rig in the table frame. Camera 0 sits at the larger azimuth (the +y side for
/// azimuth_deg = 0); replay directories call it "left".
Rig makeRig(const SimRigOptions& options = {});

}  // namespace fingertrack::sim
