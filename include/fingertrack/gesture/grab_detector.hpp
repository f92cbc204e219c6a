#pragma once
// Bend to grab, stretch to release (issue 3, "Grab / release"): hysteresis on the finger's
// flexion with a minimum dwell, emitted as GRAB / RELEASE events carrying the fingertip position,
// plus a continuous grab strength.
//
// Flexion measure: α alone (the PIP angle). β follows α through the biological coupling
// β ≈ 2/3 α and is the worse-observed angle (it needs the tip marker p3), and the simulator's grab
// truth thresholds α at 55° (SimScenario::grab_threshold_deg), so α keeps detector and truth on
// the same axis.
//
// Timing: a threshold crossing is dated by interpolating α linearly between the previous valid
// frame and the first frame past the threshold; the event fires on the first frame at least
// min_dwell_s after that instant, provided α stayed past the threshold on every frame since. The
// latency after the true crossing is therefore below min_dwell_s + one frame period.
//
// Lost track: a frame is invalid when track_valid is false or alpha / tip_position is not
// finite. An invalid frame never changes the grab state and never emits an event; it cancels any
// running dwell (the flexion was not observed to stay past the threshold). A grab in progress
// when the track is lost is kept: no RELEASE is emitted while lost; once tracking returns the
// measured α resolves it through the normal rules (a finger stretched while lost is RELEASEd
// after the dwell, at the tip position of that frame). While invalid, the output repeats the
// held grabbing flag and the last valid strength.
//
// update() and reset() run on the tracking path: no exceptions, no allocation, no NaN out.
#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack {

struct GrabOptions {
  /// α at or above which a grab starts (after the dwell).
  double grab_threshold_deg = 55.0;
  /// α at or below which a grab ends (after the dwell); below grab_threshold_deg so that noise
  /// around either threshold cannot toggle the state.
  double release_threshold_deg = 40.0;
  /// How long α must stay past a threshold before its event fires, seconds.
  double min_dwell_s = 0.02;

  /// Keys as the fields are named.
  Violations validate() const;
};

enum class GrabEventType { kNone, kGrab, kRelease };

const char* toString(GrabEventType type);

struct GrabEvent {
  GrabEventType type = GrabEventType::kNone;
  /// Time of the frame that fired the event (kNone: the frame's time).
  TimeNs t_ns = 0;
  /// Fingertip position of that frame, world metres (kNone: zero).
  Vec3 tip_position = Vec3::Zero();
};

/// Grab strength in [0, 1]: a smoothstep of α from release_threshold (0) to grab_threshold (1),
/// clamped outside; non-decreasing in α. Non-finite α gives 0.
double grabStrength(const GrabOptions& options, double alpha_rad) noexcept;

class GrabDetector {
 public:
  /// Throws InputError("GrabOptions", ...) if the options are invalid.
  explicit GrabDetector(GrabOptions options);

  struct Output {
    bool grabbing = false;
    double strength = 0.0;
    GrabEvent event;
  };

  /// One frame: t its time, alpha_rad the PIP angle, tip_position the fingertip (world),
  /// track_valid false while the tracker reports the track lost.
  Output update(TimeNs t, double alpha_rad, const Vec3& tip_position, bool track_valid) noexcept;

  /// Back to not grabbing with no pending dwell (a new track, or the tracker was reset).
  void reset() noexcept;

  const GrabOptions& options() const { return options_; }

 private:
  GrabOptions options_;
  double grab_threshold_rad_;
  double release_threshold_rad_;
  TimeNs min_dwell_ns_;

  bool grabbing_ = false;
  double strength_ = 0.0;
  /// The previous frame was valid: its α and time date the next crossing.
  bool has_previous_ = false;
  double previous_alpha_rad_ = 0.0;
  TimeNs previous_t_ns_ = 0;
  /// α is past the threshold that would toggle the state, since crossing_t_ns_.
  bool crossing_pending_ = false;
  TimeNs crossing_t_ns_ = 0;
};

}  // namespace fingertrack
