#include "fingertrack/daemon/service_notifier.hpp"

#include <systemd/sd-daemon.h>

#include <cstdlib>

namespace fingertrack {

ServiceNotifier::ServiceNotifier() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  enabled_ = socket != nullptr && socket[0] != '\0';
  std::uint64_t usec = 0;
  if (enabled_ && sd_watchdog_enabled(0, &usec) > 0)
    watchdog_interval_ns_ = static_cast<TimeNs>(usec) * 1000 / 2;
}

void ServiceNotifier::ready() noexcept {
  if (enabled_) sd_notify(0, "READY=1");
}

void ServiceNotifier::status(const std::string& text) noexcept {
  if (enabled_) sd_notifyf(0, "STATUS=%s", text.c_str());
}

void ServiceNotifier::frameFlowed(TimeNs now_ns) noexcept {
  if (watchdog_interval_ns_ <= 0 || now_ns - last_feed_ns_ < watchdog_interval_ns_) return;
  last_feed_ns_ = now_ns;
  ++watchdog_feeds_;
  sd_notify(0, "WATCHDOG=1");
}

void ServiceNotifier::stopping() noexcept {
  if (enabled_) sd_notify(0, "STOPPING=1");
}

}  // namespace fingertrack
