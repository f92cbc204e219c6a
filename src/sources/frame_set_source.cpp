#include "fingertrack/sources/frame_set_source.hpp"

#include <cstring>
#include <memory>
#include <thread>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack {
namespace {

/// Copies into the frame's image, reusing its memory once it has the size.
void copyImage(const Image& from, Image& to) {
  to.width_px = from.width_px;
  to.height_px = from.height_px;
  to.pixels.resize(from.pixels.size());
  std::memcpy(to.pixels.data(), from.pixels.data(), from.pixels.size());
}

}  // namespace

class FrameSetSource::Stream final : public CameraStream {
 public:
  Stream(FrameSetSource& owner, CameraIndex index) : owner_(owner), index_(index) {}
  GrabStatus grab(CameraFrame& frame, TimeNs /*timeout_ns*/) noexcept override {
    const GrabStatus status = owner_.grab(index_, frame);
    if (status == GrabStatus::kFrame) ++stats_.frames;
    return status;
  }
  CameraStats stats() const noexcept override { return stats_; }
  std::string name() const override { return owner_.name_ + ":" + std::to_string(index_); }

 private:
  FrameSetSource& owner_;
  CameraIndex index_;
  CameraStats stats_;
};

FrameSetSource::FrameSetSource(std::string name, int camera_count, double rate)
    : name_(std::move(name)), rate_(rate) {
  for (CameraIndex c = 0; c < camera_count; ++c)
    cameras_.push_back(std::make_unique<Stream>(*this, c));
  current_.assign(static_cast<std::size_t>(camera_count), nullptr);
}

FrameSetSource::~FrameSetSource() = default;

CameraStream& FrameSetSource::camera(CameraIndex index) {
  if (index < 0 || index >= cameraCount())
    throw InputError(name_, "camera", std::to_string(index),
                     "must be below the source's " + std::to_string(cameraCount()) + " cameras");
  return *cameras_[static_cast<std::size_t>(index)];
}

void FrameSetSource::start() { stopped_ = false; }
void FrameSetSource::stop() noexcept { stopped_ = true; }

GrabStatus FrameSetSource::grab(CameraIndex camera, CameraFrame& frame) noexcept {
  if (stopped_ || ended_) return GrabStatus::kEndOfData;
  if (camera == 0 || !have_set_) {
    if (!loadNextSet(current_, info_)) {
      ended_ = true;
      return GrabStatus::kEndOfData;
    }
    if (!have_set_) {
      first_set_t_ns_ = info_.t_ns;
      first_set_host_ = std::chrono::steady_clock::now();
    }
    have_set_ = true;
    ++sets_delivered_;
    if (rate_ > 0.0) {
      const auto due = first_set_host_ + std::chrono::nanoseconds(static_cast<std::int64_t>(
                                             static_cast<double>(info_.t_ns - first_set_t_ns_) /
                                             rate_));
      std::this_thread::sleep_until(due);
    }
    set_started_ns_ = monotonicNowNs();
  }
  const Image* image = current_[static_cast<std::size_t>(camera)];
  if (image == nullptr) return GrabStatus::kEndOfData;
  frame.camera = camera;
  frame.sequence = info_.sequence;
  frame.t_ns = info_.t_ns;
  frame.device_t_ns = kNoDeviceTime;
  frame.dropped_before = 0;
  copyImage(*image, frame.image);
  // Paced, every frame of a set arrives when the set is handed out: the copies stand for the
  // cameras' DMA, which a real rig does in parallel, while a tracker that falls behind still sees
  // its backlog (the set is handed out late).
  frame.arrival_t_ns = rate_ > 0.0 ? set_started_ns_ : monotonicNowNs();
  return GrabStatus::kFrame;
}

}  // namespace fingertrack
