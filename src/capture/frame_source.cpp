#include "fingertrack/capture/frame_source.hpp"

#include <time.h>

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

TimeNs monotonicNowNs() noexcept { return clockNs(CLOCK_MONOTONIC); }

TimeNs wallMinusMonotonicNs() noexcept {
  const TimeNs before = clockNs(CLOCK_MONOTONIC);
  const TimeNs wall = clockNs(CLOCK_REALTIME);
  const TimeNs after = clockNs(CLOCK_MONOTONIC);
  return wall - (before + (after - before) / 2);
}

}  // namespace fingertrack
