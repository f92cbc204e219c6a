#pragma once
// Maps a camera's own timestamps (GigE tick counters converted to ns, V4L2 buffer times) to host
// CLOCK_MONOTONIC, learning offset and drift online from (device time, host arrival) pairs.
// Arrivals are late by a transport delay that is never negative, jitters and sometimes grows by
// milliseconds, so the estimator follows the lower envelope of the pairs, not their mean:
// docs/clock_mapping.md explains the choice and its accuracy.
//
// One ClockMapper per camera, used by that camera's capture thread only (not thread-safe).
// observe() and toHost() never allocate and never throw; memory is fixed at construction.
#include <array>
#include <cstdint>

#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack {

struct ClockMapperOptions {
  /// Each segment of device time keeps its one pair with the least delay (a minimum filter).
  TimeNs segment_ns = 1'000'000'000;
  /// Segments in the fit's sliding window (window = segments × segment_ns). 2..kMaxSegments.
  int window_segments = 32;
  /// Closed segments needed before ready() (and before drift is estimated at all).
  int min_segments = 4;
  /// The least latency from the device's timestamp to host arrival (readout and transfer of a
  /// frame, when the device stamps the exposure). The envelope measures device time + this
  /// latency; toHost() subtracts it. Not observable from the pairs: it comes from the device.
  TimeNs min_latency_ns = 0;
  /// An arrival earlier than the mapping predicts by more than this is impossible for a steady
  /// clock (delays are ≥ 0), so the device clock jumped forward.
  TimeNs max_early_ns = 2'000'000;
  /// An arrival later than predicted by more than this, on jump_frames pairs in a row, is a
  /// device clock that jumped back (or reset), not a delay.
  TimeNs max_late_ns = 1'000'000'000;
  /// Consecutive impossible pairs that make a jump; a single one is set aside as an outlier.
  int jump_frames = 3;
  /// |drift| beyond this is not a clock but a unit or configuration error: not ready().
  double max_drift_ppm = 1000.0;

  Violations validate() const;
};

class ClockMapper {
 public:
  static constexpr int kMaxSegments = 64;

  /// Throws InputError("ClockMapperOptions", …) for invalid options (configuration time).
  explicit ClockMapper(ClockMapperOptions options = {});

  /// Feeds one pair. A device time that goes backwards, or jump_frames impossible pairs in a
  /// row, re-initialises the estimator from the current pair (counted in resets()).
  void observe(std::int64_t device_t_ns, TimeNs host_arrival_ns) noexcept;
  /// Host time of a device time. Before ready() it uses the offset of the earliest-arriving pair
  /// and no drift; before any pair it returns device_t_ns unchanged.
  TimeNs toHost(std::int64_t device_t_ns) const noexcept;
  /// How much faster the device clock runs than the host clock, in parts per million: +100
  /// means the device counts 100 µs more than the host per host second.
  double driftPpm() const noexcept;
  /// Enough segments for a drift estimate, and a plausible one.
  bool ready() const noexcept;

  /// Re-initialisations after device clock jumps since construction.
  std::int64_t resets() const noexcept { return resets_; }
  /// Pairs set aside as impossible (too early or too late for the mapping).
  std::int64_t rejected() const noexcept { return rejected_; }
  /// Pairs used since the last re-initialisation.
  std::int64_t observations() const noexcept { return observations_; }
  const ClockMapperOptions& options() const noexcept { return options_; }

 private:
  /// One pair relative to the reference pair: x = device − device_ref, y = (arrival −
  /// arrival_ref) − x, so that y = offset + drift · x + delay and stays small.
  struct Point {
    double x = 0.0;
    double y = 0.0;
  };

  void restart(std::int64_t device_t_ns, TimeNs host_arrival_ns) noexcept;
  Point relative(std::int64_t device_t_ns, TimeNs host_arrival_ns) const noexcept;
  /// y of the lower envelope at x (delay 0), the mapping itself.
  double envelope(double x) const noexcept { return offset_ + drift_ * (x - x_centre_); }
  void closeSegment() noexcept;
  void fit() noexcept;

  ClockMapperOptions options_;
  bool started_ = false;
  std::int64_t device_ref_ = 0;
  TimeNs arrival_ref_ = 0;
  std::int64_t last_device_ = 0;

  /// The open segment: its start and its lowest pair so far (lowest after removing the drift
  /// known at the time, so that a strong drift does not favour one end of the segment).
  double segment_start_x_ = 0.0;
  bool segment_has_point_ = false;
  Point segment_best_;

  /// Closed segments, a ring of the newest window_segments.
  std::array<Point, kMaxSegments> segments_{};
  int segment_count_ = 0;
  int segment_head_ = 0;

  double offset_ = 0.0;
  /// dy/dx: host ns per device ns minus one.
  double drift_ = 0.0;
  double x_centre_ = 0.0;
  int fitted_segments_ = 0;

  int impossible_in_row_ = 0;
  std::int64_t resets_ = 0;
  std::int64_t rejected_ = 0;
  std::int64_t observations_ = 0;
};

}  // namespace fingertrack
