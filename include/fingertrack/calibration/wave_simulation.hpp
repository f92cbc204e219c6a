#pragma once
// Simulated wand captures: one marker at random positions in the common field of view of a rig,
// projected through each camera's full distortion model with Gaussian pixel noise, so users and
// tests can try the self-calibration against ground truth.
#include <cstdint>
#include <vector>

#include "fingertrack/calibration/points_file.hpp"
#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack::calibration {

struct WaveOptions {
  int samples = 2000;
  double noise_px = 0.1;
  std::uint64_t seed = 1;
  /// Share of samples whose camera-1 pixel is replaced by a random one (gross outliers).
  double outlier_fraction = 0.0;
  /// Box of marker positions in the world frame (the simulated rig's workspace above the table).
  Vec3 box_min{-0.35, -0.35, 0.02};
  Vec3 box_max{0.35, 0.35, 0.5};
  /// Projections closer than this to an image border are not kept.
  double margin_px = 5.0;
  /// Samples per second of the simulated capture (sets t_ns).
  double rate_hz = 100.0;

  Violations validate() const;
};

struct SimulatedWave {
  std::vector<PointSample> samples;
  std::vector<Vec3> p_world;
  std::vector<bool> outlier;
};

/// Throws InputError when the options are invalid or the box hardly meets the common view.
SimulatedWave simulateWave(const Rig& rig, const WaveOptions& options);

/// The simulated rig with camera 1 tilted by `tilt_deg` about its own x axis, so that the optical
/// axes no longer meet (converging axes that meet leave the focal lengths undetermined).
Rig tiltedCameraRig(const Rig& rig, CameraIndex camera, double tilt_deg);

}  // namespace fingertrack::calibration
