#include "fingertrack/capture/frame_pool.hpp"

#include <algorithm>

namespace fingertrack {

FramePool::FramePool(int capacity, int width_px, int height_px)
    : frames_(static_cast<size_t>(std::max(capacity, 1))) {
  free_.reserve(frames_.size());
  in_use_.assign(frames_.size(), false);
  for (CameraFrame& frame : frames_) {
    if (width_px > 0 && height_px > 0) frame.image = Image(width_px, height_px);
    free_.push_back(&frame);
  }
  // Handed out in order: the first acquire gets frames_[0], which keeps offline runs readable.
  std::reverse(free_.begin(), free_.end());
}

CameraFrame* FramePool::acquire() noexcept {
  std::lock_guard lock(mutex_);
  if (free_.empty()) {
    ++exhausted_;
    return nullptr;
  }
  CameraFrame* frame = free_.back();
  free_.pop_back();
  in_use_[static_cast<size_t>(frame - frames_.data())] = true;
  return frame;
}

void FramePool::release(CameraFrame* frame) noexcept {
  if (frame == nullptr) return;
  std::lock_guard lock(mutex_);
  // Pointers are compared as integers: relational comparison of unrelated pointers is undefined.
  const auto address = reinterpret_cast<std::uintptr_t>(frame);
  const auto begin = reinterpret_cast<std::uintptr_t>(frames_.data());
  const auto end = reinterpret_cast<std::uintptr_t>(frames_.data() + frames_.size());
  if (address < begin || address >= end || (address - begin) % sizeof(CameraFrame) != 0) {
    ++misreleased_;
    return;
  }
  const auto index = static_cast<size_t>((address - begin) / sizeof(CameraFrame));
  if (!in_use_[index]) {
    ++misreleased_;
    return;
  }
  in_use_[index] = false;
  free_.push_back(frame);  // never reallocates: capacity is the pool size
}

void FramePool::release(FrameSet& set) noexcept {
  for (int c = 0; c < set.camera_count; ++c) {
    release(set.frames[static_cast<size_t>(c)]);
    set.frames[static_cast<size_t>(c)] = nullptr;
  }
  set.camera_count = 0;
}

int FramePool::available() const noexcept {
  std::lock_guard lock(mutex_);
  return static_cast<int>(free_.size());
}

std::int64_t FramePool::exhausted() const noexcept {
  std::lock_guard lock(mutex_);
  return exhausted_;
}

std::int64_t FramePool::misreleased() const noexcept {
  std::lock_guard lock(mutex_);
  return misreleased_;
}

}  // namespace fingertrack
