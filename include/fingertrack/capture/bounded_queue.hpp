#pragma once
// The hand-over between threads of the live pipeline (docs/pairing.md, "Stereo pairing and
// queues"): capture threads push, the tracking thread pops. A full queue drops its oldest element
// rather than blocking the producer, because a camera that waits loses frames in the driver,
// and the newest frame is the one tracking wants. Whatever the queue drops or refuses is handed
// back to the caller, so pooled frames always find their way back to the pool.
#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <optional>
#include <utility>
#include <vector>

#include "fingertrack/core/types.hpp"

namespace fingertrack {

template <class T>
class BoundedQueue {
 public:
  /// Allocates the ring once; nothing allocates afterwards. capacity ≥ 1.
  explicit BoundedQueue(std::size_t capacity) : ring_(capacity < 1 ? 1 : capacity) {}

  BoundedQueue(const BoundedQueue&) = delete;
  BoundedQueue& operator=(const BoundedQueue&) = delete;

  /// Appends `value` and wakes one waiting consumer. Returns what the caller must dispose of:
  /// the oldest element when the queue was full (counted in dropped()), `value` itself when the
  /// queue is closed, nothing otherwise.
  std::optional<T> push(T value) {
    std::optional<T> displaced;
    {
      std::lock_guard lock(mutex_);
      if (closed_) return std::optional<T>(std::move(value));
      if (size_ == ring_.size()) {
        displaced.emplace(std::move(ring_[head_]));
        head_ = next(head_);
        --size_;
        ++dropped_;
      }
      ring_[index(size_)] = std::move(value);
      ++size_;
      ++pushed_;
    }
    ready_.notify_one();
    return displaced;
  }

  /// Waits up to timeout_ns for an element. Returns nothing on timeout, and at once when the
  /// queue is closed and empty; a closed queue still hands out what it holds, so the consumer
  /// can drain it at shutdown.
  std::optional<T> pop(TimeNs timeout_ns) {
    std::unique_lock lock(mutex_);
    ready_.wait_for(lock, std::chrono::nanoseconds(timeout_ns < 0 ? 0 : timeout_ns),
                    [this] { return size_ > 0 || closed_; });
    return takeLocked();
  }

  std::optional<T> tryPop() {
    std::lock_guard lock(mutex_);
    return takeLocked();
  }

  /// Refuses further pushes and wakes every waiting consumer. Idempotent.
  void close() {
    {
      std::lock_guard lock(mutex_);
      closed_ = true;
    }
    ready_.notify_all();
  }

  bool closed() const {
    std::lock_guard lock(mutex_);
    return closed_;
  }
  std::size_t size() const {
    std::lock_guard lock(mutex_);
    return size_;
  }
  std::size_t capacity() const { return ring_.size(); }
  /// Elements pushed out by newer ones since construction.
  std::int64_t dropped() const {
    std::lock_guard lock(mutex_);
    return dropped_;
  }
  /// Elements accepted by push() since construction (dropped ones included).
  std::int64_t pushed() const {
    std::lock_guard lock(mutex_);
    return pushed_;
  }

 private:
  std::size_t next(std::size_t i) const { return i + 1 == ring_.size() ? 0 : i + 1; }
  std::size_t index(std::size_t offset) const { return (head_ + offset) % ring_.size(); }

  std::optional<T> takeLocked() {
    if (size_ == 0) return std::nullopt;
    std::optional<T> value(std::move(ring_[head_]));
    head_ = next(head_);
    --size_;
    return value;
  }

  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::vector<T> ring_;
  std::size_t head_ = 0;
  std::size_t size_ = 0;
  bool closed_ = false;
  std::int64_t dropped_ = 0;
  std::int64_t pushed_ = 0;
};

}  // namespace fingertrack
