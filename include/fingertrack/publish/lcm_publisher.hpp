#pragma once
// Publishes encoded LCM messages without ever blocking the tracking thread on the network
// (docs/lcm.md, "Publisher"). publish() encodes the message (the generated encode() into a
// buffer of the publisher's own) and either
//   - threaded: hands the bytes to a bounded queue that a publish thread empties with
//     lcm_publish; when the queue is full the OLDEST message is dropped and counted, or
//   - synchronous (the deterministic offline path): calls lcm_publish right away, on the
//     caller's thread.
// Both use the same encoding and sending code. For poses the caller passes the host
// CLOCK_MONOTONIC time the frame set was complete; the publisher measures from then until
// lcm_publish returned and keeps the last latency_window values for p50 / p99.
//
// publish() never throws and allocates only while its buffers grow to the largest message seen
// (they start at initial_message_bytes, enough for poses, events and status).
#include <array>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "fingertrack/capture/bounded_queue.hpp"
#include "fingertrack/capture/frame_source.hpp"
#include "fingertrack/capture/sample_window.hpp"
#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"

// Forward declaration of the LCM C handle, so users of this header need not include lcm.h.
extern "C" {
typedef struct _lcm_t lcm_t;  // NOLINT: the name lcm.h gives it
}

namespace fingertrack {

/// Multicast on the loopback-only TTL 0: the messages stay on this host (docs/lcm.md tells how
/// to open it to a LAN).
inline constexpr const char* kDefaultLcmUrl = "udpm://239.255.76.67:7667?ttl=0";

/// A pair_complete_ns meaning "no latency sample" (non-pose messages).
inline constexpr TimeNs kNoPairTime = INT64_MIN;

struct LcmPublisherOptions {
  std::string url = kDefaultLcmUrl;
  /// False: lcm_publish on the caller's thread (offline runs, tests).
  bool threaded = true;
  /// Messages waiting for the publish thread; one more arriving drops the oldest.
  int queue_capacity = 64;
  std::size_t initial_message_bytes = 4096;
  /// Latency samples kept for the percentiles.
  int latency_window = 4096;

  Violations validate() const;
};

struct PublisherStats {
  std::int64_t published = 0;
  /// Dropped from a full queue (threaded mode only).
  std::int64_t dropped = 0;
  /// lcm_publish returned an error, or the channel name was too long.
  std::int64_t failed = 0;
  /// Pair complete → lcm_publish returned, over the latency window, microseconds.
  double latency_p50_us = 0.0;
  double latency_p99_us = 0.0;
  std::int64_t latency_samples = 0;
};

class LcmPublisher {
 public:
  /// Throws InputError("--lcm-url", "lcm_url", url, rule) when LCM cannot open the URL, and
  /// InputError("LcmPublisherOptions", …) for invalid options.
  explicit LcmPublisher(LcmPublisherOptions options = {});
  /// Publishes what is still queued, then stops the thread.
  ~LcmPublisher();
  LcmPublisher(const LcmPublisher&) = delete;
  LcmPublisher& operator=(const LcmPublisher&) = delete;

  /// Any generated LCM type. channel must be shorter than kMaxChannelLength. False when the
  /// message could not be encoded or (synchronous) sent. Thread-safe.
  template <class Message>
  bool publish(const char* channel, const Message& message,
               TimeNs pair_complete_ns = kNoPairTime) noexcept {
    std::lock_guard producer(producer_mutex_);
    const int size = message.getEncodedSize();
    if (size < 0 || !reserve(staging_, static_cast<std::size_t>(size))) return countFailure();
    if (message.encode(staging_.data(), 0, size) != size) return countFailure();
    return submit(channel, static_cast<std::size_t>(size), pair_complete_ns);
  }

  /// Blocks until every message queued before the call has been handed to lcm_publish.
  void flush();

  PublisherStats stats() const;
  const LcmPublisherOptions& options() const { return options_; }

  static constexpr std::size_t kMaxChannelLength = 64;

 private:
  struct Slot {
    std::array<char, kMaxChannelLength> channel{};
    std::vector<std::uint8_t> bytes;
    std::size_t size = 0;
    TimeNs pair_complete_ns = kNoPairTime;
  };

  static bool reserve(std::vector<std::uint8_t>& buffer, std::size_t size) noexcept;
  bool countFailure() noexcept;
  /// staging_[0, size) is the encoded message; producer_mutex_ is held.
  bool submit(const char* channel, std::size_t size, TimeNs pair_complete_ns) noexcept;
  /// The one place lcm_publish is called.
  bool send(const Slot& slot) noexcept;
  void run();

  LcmPublisherOptions options_;
  lcm_t* lcm_ = nullptr;

  std::mutex producer_mutex_;
  std::vector<std::uint8_t> staging_;
  Slot sync_slot_;

  // Threaded mode. Buffers circulate staging → queue → publish thread → free list → staging, so
  // none is allocated after the start; a message dropped from the full queue gives its buffer
  // straight back to the producer.
  BoundedQueue<Slot> queue_;
  BoundedQueue<std::vector<std::uint8_t>> free_buffers_;
  std::mutex completed_mutex_;
  std::condition_variable completed_changed_;
  /// Messages the publish thread has finished with (sent or failed).
  std::int64_t completed_ = 0;
  std::thread thread_;

  mutable std::mutex stats_mutex_;
  PublisherStats counters_;
  SampleWindow latency_us_;
};

}  // namespace fingertrack
