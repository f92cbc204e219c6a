#include "fingertrack/capture/frame_source.hpp"

#include <time.h>

#include <algorithm>
#include <cmath>

namespace fingertrack {

const char* toString(GrabStatus status) {
  switch (status) {
    case GrabStatus::kFrame: return "frame";
    case GrabStatus::kTimeout: return "timeout";
    case GrabStatus::kEndOfData: return "end of data";
    case GrabStatus::kDeviceLost: return "device lost";
  }
  return "unknown";
}

namespace {

TimeNs clockNs(clockid_t clock) noexcept {
  timespec ts{};
  clock_gettime(clock, &ts);
  return static_cast<TimeNs>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

std::int64_t SequenceContinuation::next(std::int64_t device_sequence, TimeNs t_ns) noexcept {
  if (resumed_ && have_last_) {
    std::int64_t periods = 1;
    if (last_ > anchor_ && last_t_ns_ > anchor_t_ns_ && t_ns > last_t_ns_) {
      // The mean period since the device (re)started: one interval's jitter would be multiplied
      // by the periods of the absence.
      const double period = static_cast<double>(last_t_ns_ - anchor_t_ns_) / static_cast<double>(last_ - anchor_);
      periods = std::max<std::int64_t>(1, std::llround(static_cast<double>(t_ns - last_t_ns_) / period));
    }
    offset_ = last_ + periods - device_sequence;
  }
  if (resumed_ || !have_last_) {
    anchor_ = device_sequence + offset_;
    anchor_t_ns_ = t_ns;
  }
  resumed_ = false;
  have_last_ = true;
  last_ = device_sequence + offset_;
  last_t_ns_ = t_ns;
  return last_;
}

TimeNs monotonicNowNs() noexcept { return clockNs(CLOCK_MONOTONIC); }

TimeNs wallMinusMonotonicNs() noexcept {
  const TimeNs before = clockNs(CLOCK_MONOTONIC);
  const TimeNs wall = clockNs(CLOCK_REALTIME);
  const TimeNs after = clockNs(CLOCK_MONOTONIC);
  return wall - (before + (after - before) / 2);
}

}  // namespace fingertrack
