#pragma once
// Glove fitting: a user's own glove measured with a calibrated rig, so nobody edits lengths by
// hand. The link lengths are the mean distances between consecutive balls over a capture of the
// gloved hand moving and bending; the fingertip hot spot comes from a pivot capture, the tip held
// on one table point while the finger rotates about it: the point fixed in the world is the hot
// spot, and its offset in the distal frame is the glove's tip_offset (docs/calibration.md).
#include <array>
#include <span>
#include <string>

#include "fingertrack/calibration/ball_capture.hpp"
#include "fingertrack/model/glove.hpp"

namespace fingertrack::calibration {

struct GloveFitOptions {
  IdentificationOptions identification{1.0, 0.15};
  int min_frames = 30;
  int min_pivot_frames = 30;
  /// The pivot is refused when the finger rotated too little about the tip: the smallest
  /// singular value of the pivot system over the largest must exceed this.
  double min_pivot_conditioning = 0.05;
  /// The pivot is refused when the hot spot moves more than this (RMS): the tip slid.
  double max_pivot_rms_m = 0.002;

  Violations validate() const;
};

struct GloveFit {
  /// The nominal glove with the measured link lengths and tip offset.
  GloveModel glove;
  std::array<double, 3> link_sigma_m{0, 0, 0};
  /// The table point the tip was held on, world frame.
  Vec3 pivot_world{0, 0, 0};
  /// RMS distance of the per-frame hot spot from pivot_world.
  double pivot_rms_m = 0.0;
  int frames = 0;
  int pivot_frames = 0;
};

/// `rig` must be metric (a calibration file). `nominal` orders the balls (its lengths need only
/// be roughly right) and supplies the glove's id, handedness and ball size. The moving capture
/// measures the lengths; the pivot capture measures the tip offset (its frames count for the
/// lengths too). Throws InputError(source, ...) for a capture that cannot determine them.
GloveFit fitGlove(const Rig& rig, const GloveModel& nominal, std::span<const BlobFrame> moving,
                  std::span<const BlobFrame> pivot, const GloveFitOptions& options = {},
                  const std::string& source = "glove capture");

/// The fit as text for people: lengths with sigmas, tip offset, pivot RMS.
std::string formatGloveFit(const GloveFit& fit);

}  // namespace fingertrack::calibration
