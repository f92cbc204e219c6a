#include "fingertrack/publish/lcm_publisher.hpp"

#include <lcm/lcm.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstring>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack {
namespace {

/// The q-quantile of samples (reordered): the sample of rank floor(q · n), as
/// evaluation's percentiles() takes it.
double quantile(std::vector<TimeNs>& samples, double q) {
  const std::size_t k = std::min(samples.size() - 1,
                                 static_cast<std::size_t>(std::floor(q * static_cast<double>(samples.size()))));
  std::nth_element(samples.begin(), samples.begin() + static_cast<std::ptrdiff_t>(k), samples.end());
  return static_cast<double>(samples[k]);
}

}  // namespace

TimeNs monotonicNowNs() noexcept {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<TimeNs>(now.tv_sec) * 1'000'000'000 + now.tv_nsec;
}

Violations LcmPublisherOptions::validate() const {
  Checks checks;
  checks.require(!url.empty(), "url", url, "must not be empty");
  checks.atLeast("queue_capacity", queue_capacity, 1);
  checks.atLeast("initial_message_bytes", static_cast<double>(initial_message_bytes), 1);
  checks.atLeast("latency_window", latency_window, 1);
  return checks.take();
}

LcmPublisher::LcmPublisher(LcmPublisherOptions options) : options_(std::move(options)) {
  throwIfInvalid("LcmPublisherOptions", options_.validate());
  lcm_ = lcm_create(options_.url.c_str());
  if (lcm_ == nullptr) {
    throw InputError("--lcm-url", "lcm_url", options_.url,
                     "LCM cannot open it (a provider URL such as udpm://239.255.76.67:7667?ttl=0; "
                     "udpm needs a multicast route, e.g. ip route add 239.0.0.0/8 dev lo)");
  }
  staging_.resize(options_.initial_message_bytes);
  latency_ns_.assign(static_cast<std::size_t>(options_.latency_window), 0);
  percentile_scratch_.reserve(latency_ns_.size());
  if (options_.threaded) {
    ring_.resize(static_cast<std::size_t>(options_.queue_capacity));
    for (Slot& slot : ring_) slot.bytes.resize(options_.initial_message_bytes);
    in_flight_.bytes.resize(options_.initial_message_bytes);
    thread_ = std::thread([this] { run(); });
  }
}

LcmPublisher::~LcmPublisher() {
  if (thread_.joinable()) {
    {
      std::lock_guard lock(queue_mutex_);
      stopping_ = true;
    }
    queue_changed_.notify_all();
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
  Slot* slot = &sync_slot_;
  std::unique_lock lock(queue_mutex_, std::defer_lock);
  if (options_.threaded) {
    lock.lock();
    if (count_ == ring_.size()) {
      head_ = (head_ + 1) % ring_.size();
      --count_;
      std::lock_guard stats_lock(stats_mutex_);
      ++counters_.dropped;
    }
    slot = &ring_[(head_ + count_) % ring_.size()];
  }
  std::memcpy(slot->channel.data(), channel, channel_length + 1);
  std::swap(slot->bytes, staging_);
  slot->size = size;
  slot->pair_complete_ns = pair_complete_ns;
  if (!options_.threaded) {
    const bool sent = send(*slot);
    std::swap(slot->bytes, staging_);
    return sent;
  }
  ++count_;
  lock.unlock();
  queue_changed_.notify_all();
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
    latency_ns_[latency_next_] = returned_ns - slot.pair_complete_ns;
    latency_next_ = (latency_next_ + 1) % latency_ns_.size();
    latency_count_ = std::min(latency_count_ + 1, latency_ns_.size());
    ++counters_.latency_samples;
  }
  return true;
}

void LcmPublisher::run() {
  std::unique_lock lock(queue_mutex_);
  for (;;) {
    queue_changed_.wait(lock, [this] { return count_ > 0 || stopping_; });
    if (count_ == 0) return;
    Slot& next = ring_[head_];
    std::swap(in_flight_.bytes, next.bytes);
    in_flight_.channel = next.channel;
    in_flight_.size = next.size;
    in_flight_.pair_complete_ns = next.pair_complete_ns;
    head_ = (head_ + 1) % ring_.size();
    --count_;
    sending_ = true;
    lock.unlock();
    send(in_flight_);
    lock.lock();
    sending_ = false;
    queue_changed_.notify_all();
  }
}

void LcmPublisher::flush() {
  if (!options_.threaded) return;
  std::unique_lock lock(queue_mutex_);
  queue_changed_.wait(lock, [this] { return count_ == 0 && !sending_; });
}

PublisherStats LcmPublisher::stats() const {
  std::lock_guard lock(stats_mutex_);
  PublisherStats stats = counters_;
  if (latency_count_ > 0) {
    percentile_scratch_.assign(latency_ns_.begin(),
                               latency_ns_.begin() + static_cast<std::ptrdiff_t>(latency_count_));
    stats.latency_p50_us = quantile(percentile_scratch_, 0.50) / 1000.0;
    stats.latency_p99_us = quantile(percentile_scratch_, 0.99) / 1000.0;
  }
  return stats;
}

}  // namespace fingertrack
