#pragma once
// systemd's notify protocol (Type=notify): READY once the source streams, STATUS with the live
// one-line status, WATCHDOG only while frames flow, so a rig that stops delivering gets the
// service restarted. Outside systemd (no NOTIFY_SOCKET) every call does nothing.
#include <cstdint>
#include <string>

#include "fingertrack/core/types.hpp"

namespace fingertrack {

class ServiceNotifier {
 public:
  /// Reads NOTIFY_SOCKET and WATCHDOG_USEC from the environment.
  ServiceNotifier();

  bool enabled() const { return enabled_; }
  /// Half of WatchdogSec, as systemd recommends; 0 when the watchdog is off.
  TimeNs watchdogIntervalNs() const { return watchdog_interval_ns_; }

  void ready() noexcept;
  void status(const std::string& text) noexcept;
  /// Feeds the watchdog when its interval has passed since the last feed; `now_ns` is host
  /// CLOCK_MONOTONIC. Call it for frame sets that were tracked, never from a timer.
  void frameFlowed(TimeNs now_ns) noexcept;
  void stopping() noexcept;

  std::int64_t watchdogFeeds() const { return watchdog_feeds_; }

 private:
  bool enabled_ = false;
  TimeNs watchdog_interval_ns_ = 0;
  TimeNs last_feed_ns_ = 0;
  std::int64_t watchdog_feeds_ = 0;
};

}  // namespace fingertrack
