#include "fingertrack/gesture/grab_detector.hpp"

#include <algorithm>
#include <cmath>

namespace fingertrack {

Violations GrabOptions::validate() const {
  Checks checks;
  checks.inRange("grab_threshold_deg", grab_threshold_deg, 0.0, 180.0);
  checks.inRange("release_threshold_deg", release_threshold_deg, 0.0, 180.0);
  // A strictly positive gap is the hysteresis; it also keeps the strength ramp well defined.
  checks.require(!(release_threshold_deg >= grab_threshold_deg), "release_threshold_deg",
                 formatValue(release_threshold_deg), "must be < grab_threshold_deg");
  // The upper bound keeps the dwell representable in nanoseconds with room to spare.
  checks.inRange("min_dwell_s", min_dwell_s, 0.0, 3600.0);
  return checks.take();
}

const char* toString(GrabEventType type) {
  switch (type) {
    case GrabEventType::kNone: return "none";
    case GrabEventType::kGrab: return "grab";
    case GrabEventType::kRelease: return "release";
  }
  return "unknown";
}

double grabStrength(const GrabOptions& options, double alpha_rad) noexcept {
  if (!std::isfinite(alpha_rad)) return 0.0;
  const double release = degToRad(options.release_threshold_deg);
  const double grab = degToRad(options.grab_threshold_deg);
  const double x = std::clamp((alpha_rad - release) / (grab - release), 0.0, 1.0);
  // Smoothstep: zero slope at both thresholds, so the strength does not jump when α enters or
  // leaves the ramp.
  return x * x * (3.0 - 2.0 * x);
}

GrabDetector::GrabDetector(GrabOptions options)
    : options_(options),
      grab_threshold_rad_(degToRad(options.grab_threshold_deg)),
      release_threshold_rad_(degToRad(options.release_threshold_deg)),
      min_dwell_ns_(0) {
  throwIfInvalid("GrabOptions", options_.validate());
  min_dwell_ns_ = std::llround(options_.min_dwell_s * 1e9);
}

void GrabDetector::reset() noexcept {
  grabbing_ = false;
  strength_ = 0.0;
  has_previous_ = false;
  crossing_pending_ = false;
}

GrabDetector::Output GrabDetector::update(TimeNs t, double alpha_rad, const Vec3& tip_position,
                                          bool track_valid) noexcept {
  Output out;
  out.event.t_ns = t;
  const bool valid = track_valid && std::isfinite(alpha_rad) && tip_position.allFinite();
  // A clock that runs backwards cannot date a crossing or measure a dwell: start over from here.
  if (!valid || (has_previous_ && t < previous_t_ns_)) {
    has_previous_ = false;
    crossing_pending_ = false;
  }
  if (!valid) {
    out.grabbing = grabbing_;
    out.strength = strength_;
    return out;
  }

  strength_ = grabStrength(options_, alpha_rad);
  const double threshold = grabbing_ ? release_threshold_rad_ : grab_threshold_rad_;
  const bool past_threshold = grabbing_ ? alpha_rad <= threshold : alpha_rad >= threshold;
  if (!past_threshold) {
    crossing_pending_ = false;
  } else if (!crossing_pending_) {
    crossing_pending_ = true;
    crossing_t_ns_ = t;
    const double step = alpha_rad - previous_alpha_rad_;
    if (has_previous_ && step != 0.0) {
      // The previous frame was on the other side: date the crossing inside the frame interval
      // so that the dwell counts from the crossing, not from the first frame past it.
      const double fraction = std::clamp((threshold - previous_alpha_rad_) / step, 0.0, 1.0);
      crossing_t_ns_ = previous_t_ns_ +
                       std::llround(fraction * static_cast<double>(t - previous_t_ns_));
    }
  }
  if (crossing_pending_ && t - crossing_t_ns_ >= min_dwell_ns_) {
    grabbing_ = !grabbing_;
    crossing_pending_ = false;
    out.event = {grabbing_ ? GrabEventType::kGrab : GrabEventType::kRelease, t, tip_position};
  }

  has_previous_ = true;
  previous_alpha_rad_ = alpha_rad;
  previous_t_ns_ = t;
  out.grabbing = grabbing_;
  out.strength = strength_;
  return out;
}

}  // namespace fingertrack
