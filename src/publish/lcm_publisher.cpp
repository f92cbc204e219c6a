#include "fingertrack/publish/lcm_publisher.hpp"

#include <lcm/lcm.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack {
Violations LcmPublisherOptions::validate() const {
  Checks checks;
  checks.require(!url.empty(), "url", url, "must not be empty");
  checks.atLeast("queue_capacity", queue_capacity, 1);
  checks.atLeast("initial_message_bytes", static_cast<double>(initial_message_bytes), 1);
  checks.atLeast("latency_window", latency_window, 1);
  return checks.take();
}

LcmPublisher::LcmPublisher(LcmPublisherOptions options)
    : options_((throwIfInvalid("LcmPublisherOptions", options.validate()), std::move(options))),
      queue_(options_.threaded ? static_cast<std::size_t>(options_.queue_capacity) : 1),
      // Room for every buffer there is, so that returning one never displaces another.
      free_buffers_(options_.threaded ? static_cast<std::size_t>(options_.queue_capacity) + 2 : 1),
      latency_us_(static_cast<std::size_t>(options_.latency_window)) {
  lcm_ = lcm_create(options_.url.c_str());
  if (lcm_ == nullptr) {
    throw InputError("--lcm-url", "lcm_url", options_.url,
                     "LCM cannot open it (a provider URL such as udpm://239.255.76.67:7667?ttl=0; "
                     "udpm needs a multicast route, e.g. ip route add 239.0.0.0/8 dev lo)");
  }
  staging_.resize(options_.initial_message_bytes);
  if (options_.threaded) {
    // One per queue place and one in flight; the producer holds staging_.
    for (int i = 0; i <= options_.queue_capacity; ++i) {
      free_buffers_.push(std::vector<std::uint8_t>(options_.initial_message_bytes));
    }
    thread_ = std::thread([this] { run(); });
  }
}

LcmPublisher::~LcmPublisher() {
  if (thread_.joinable()) {
    queue_.close();
    thread_.join();
  }
  lcm_destroy(lcm_);
}

bool LcmPublisher::reserve(std::vector<std::uint8_t>& buffer, std::size_t size) noexcept {
  if (buffer.size() >= size) return true;
  try {
    buffer.resize(size);
  } catch (...) {
    return false;
  }
  return true;
}

bool LcmPublisher::countFailure() noexcept {
  std::lock_guard lock(stats_mutex_);
  ++counters_.failed;
  return false;
}

bool LcmPublisher::submit(const char* channel, std::size_t size, TimeNs pair_complete_ns) noexcept {
  const std::size_t channel_length = std::strlen(channel);
  if (channel_length >= kMaxChannelLength) return countFailure();
  Slot& slot = sync_slot_;
  std::memcpy(slot.channel.data(), channel, channel_length + 1);
  slot.size = size;
  slot.pair_complete_ns = pair_complete_ns;
  std::swap(slot.bytes, staging_);
  if (!options_.threaded) {
    const bool sent = send(slot);
    std::swap(slot.bytes, staging_);
    return sent;
  }
  std::optional<Slot> displaced = queue_.push(std::move(slot));
  if (displaced) {
    // The oldest message, dropped, or (closed queue) this one, refused.
    staging_ = std::move(displaced->bytes);
  } else if (std::optional<std::vector<std::uint8_t>> buffer = free_buffers_.tryPop()) {
    staging_ = std::move(*buffer);
  }
  // Otherwise staging_ is empty and grows on the next message: only if the thread holds more
  // buffers than the queue has places, which it does not.
  return true;
}

bool LcmPublisher::send(const Slot& slot) noexcept {
  const int status = lcm_publish(lcm_, slot.channel.data(), slot.bytes.data(),
                                 static_cast<unsigned int>(slot.size));
  const TimeNs returned_ns = monotonicNowNs();
  std::lock_guard lock(stats_mutex_);
  if (status != 0) {
    ++counters_.failed;
    return false;
  }
  ++counters_.published;
  if (slot.pair_complete_ns != kNoPairTime) {
    latency_us_.add(1e-3 * static_cast<double>(returned_ns - slot.pair_complete_ns));
    ++counters_.latency_samples;
  }
  return true;
}

void LcmPublisher::run() {
  constexpr TimeNs kWaitNs = 100'000'000;
  while (!queue_.closed() || queue_.size() > 0) {
    std::optional<Slot> slot = queue_.pop(kWaitNs);
    if (!slot) continue;
    send(*slot);
    free_buffers_.push(std::move(slot->bytes));
    {
      std::lock_guard lock(completed_mutex_);
      ++completed_;
    }
    completed_changed_.notify_all();
  }
}

void LcmPublisher::flush() {
  if (!options_.threaded) return;
  // Dropping takes the oldest first, so everything queued before now is done once as many
  // messages have been sent or dropped as had been pushed.
  const std::int64_t target = queue_.pushed();
  std::unique_lock lock(completed_mutex_);
  completed_changed_.wait(lock, [&] { return completed_ + queue_.dropped() >= target; });
}

PublisherStats LcmPublisher::stats() const {
  std::lock_guard lock(stats_mutex_);
  PublisherStats stats = counters_;
  stats.dropped = queue_.dropped();
  stats.latency_p50_us = latency_us_.percentile(0.50);
  stats.latency_p99_us = latency_us_.percentile(0.99);
  return stats;
}

}  // namespace fingertrack
