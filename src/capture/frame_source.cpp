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
    if (period_ns_ > 0 && t_ns > last_t_ns_)
      periods = std::max<std::int64_t>(1, std::llround(static_cast<double>(t_ns - last_t_ns_) / static_cast<double>(period_ns_)));
    offset_ = last_ + periods - device_sequence;
  } else if (have_last_ && device_sequence + offset_ > last_ && t_ns > last_t_ns_) {
    period_ns_ = (t_ns - last_t_ns_) / (device_sequence + offset_ - last_);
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
