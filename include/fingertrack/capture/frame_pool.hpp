#pragma once
// A fixed pool of CameraFrames shared by the capture threads, the stereo pairer and the tracking
// thread, so that frames travel by pointer and nothing allocates per frame: a capture thread
// acquires a free frame and grabs into it, the pairer groups frames into FrameSets, the tracking
// thread releases a set once it is done with it (docs/pairing.md). Every party that gives up a
// frame (a drop, a full queue) releases it here.
#include <array>
#include <cstdint>
#include <mutex>
#include <vector>

#include "fingertrack/capture/frame_source.hpp"

namespace fingertrack {

/// Cameras a FrameSet can hold; the rig has two, the arrays leave room for a few more.
inline constexpr int kMaxCameras = 8;

/// One frame of every camera of the rig with matching times. frames[c] belongs to camera c.
struct FrameSet {
  std::array<CameraFrame*, kMaxCameras> frames{};
  int camera_count = 0;
  /// Mean of the frames' t_ns: the set's time on the run's clock.
  TimeNs t_ns = 0;
  /// Latest minus earliest t_ns of the set.
  TimeNs skew_ns = 0;
  /// The latest arrival of the set's frames (latency is measured from it).
  TimeNs arrival_t_ns = 0;
  /// Number of the set since the pairer started, from 0.
  std::int64_t index = 0;
};

class FramePool {
 public:
  /// Allocates `capacity` frames (≥ 1); with a size, also their images, so that not even the
  /// first frames of a run allocate.
  explicit FramePool(int capacity, int width_px = 0, int height_px = 0);

  FramePool(const FramePool&) = delete;
  FramePool& operator=(const FramePool&) = delete;

  /// A free frame, or nullptr when all are in use (counted in exhausted()). Thread-safe.
  CameraFrame* acquire() noexcept;
  /// Returns a frame acquired from this pool. nullptr is ignored; a frame that is not from this
  /// pool or is already free is ignored and counted in misreleased(). Thread-safe.
  void release(CameraFrame* frame) noexcept;
  /// Releases every frame of the set and clears it.
  void release(FrameSet& set) noexcept;

  int capacity() const noexcept { return static_cast<int>(frames_.size()); }
  int available() const noexcept;
  std::int64_t exhausted() const noexcept;
  std::int64_t misreleased() const noexcept;

 private:
  std::vector<CameraFrame> frames_;
  mutable std::mutex mutex_;
  std::vector<CameraFrame*> free_;
  std::vector<bool> in_use_;
  std::int64_t exhausted_ = 0;
  std::int64_t misreleased_ = 0;
};

}  // namespace fingertrack
