#pragma once
// Simulated glove and wand captures at the measurement level, next to the simulated wave
// (wave_simulation.hpp): the balls at random poses in the common field of view, projected through
// each camera's full model with Gaussian pixel noise, each camera's blobs shuffled, and gross
// outliers (one blob of a frame replaced by a random pixel).
#include <cstdint>
#include <vector>

#include "fingertrack/calibration/ball_capture.hpp"
#include "fingertrack/camera/rig.hpp"
#include "fingertrack/model/glove.hpp"

namespace fingertrack::calibration {

struct BallCaptureOptions {
  int frames = 500;
  double noise_px = 0.1;
  std::uint64_t seed = 1;
  /// Share of frames in which one blob of one camera is replaced by a random pixel.
  double outlier_fraction = 0.0;
  /// Box of the first ball's positions (the hand's, or the wand's centre), world frame.
  Vec3 box_min{-0.3, -0.3, 0.05};
  Vec3 box_max{0.3, 0.3, 0.45};
  double margin_px = 5.0;
  /// Two blobs closer than this in an image would merge into one: such frames are not kept.
  double min_blob_separation_px = 12.0;
  /// Largest flexion α and β of the glove, radians.
  double max_flex = degToRad(70.0);
  double rate_hz = 100.0;

  Violations validate() const;
};

struct SimulatedBallCapture {
  BallCapture capture;
  /// Per frame, the balls in layout order, world frame.
  std::vector<std::vector<Vec3>> balls_world;
  std::vector<bool> outlier;
};

/// The gloved hand moving and bending in the box at random orientations.
SimulatedBallCapture simulateGloveCapture(const Rig& rig, const GloveModel& glove, const BallCaptureOptions& options);
/// A wand of two balls `length_m` apart, its centre in the box, at random directions.
SimulatedBallCapture simulateWandCapture(const Rig& rig, double length_m, const BallCaptureOptions& options);
/// Pivot capture for glove fitting: the fingertip hot spot held on `pivot_world` (on the table)
/// while the finger rotates and bends above it. The box is ignored.
SimulatedBallCapture simulatePivotCapture(const Rig& rig, const GloveModel& glove, const Vec3& pivot_world,
                                          const BallCaptureOptions& options);

}  // namespace fingertrack::calibration
