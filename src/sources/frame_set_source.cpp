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
  // Recorded and simulated frames have no device to come back.
  bool reconnect() noexcept override { return false; }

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
  bool starts_set = false;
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
    if (rate_ > 0.0)
      set_due_ = first_set_host_ + std::chrono::nanoseconds(static_cast<std::int64_t>(
                                       static_cast<double>(info_.t_ns - first_set_t_ns_) / rate_));
    starts_set = true;
  }
  const Image* image = current_[static_cast<std::size_t>(camera)];
  if (image == nullptr) return GrabStatus::kEndOfData;
  frame.camera = camera;
  frame.sequence = info_.sequence;
  frame.t_ns = info_.t_ns;
  frame.device_t_ns = kNoDeviceTime;
  frame.dropped_before = 0;
  // The copy stands for the camera's DMA: a frame is complete once it is in host memory, and
  // paced it is not complete before its due time. The first camera's copy happens before the
  // wait, as a real camera's transfer happens before the driver signals the frame; the others
  // follow at once (their transfers would have run in parallel), so the latency from the pair's
  // completion never counts a copy.
  copyImage(*image, frame.image);
  if (rate_ > 0.0 && starts_set) std::this_thread::sleep_until(set_due_);
  const TimeNs now_ns = monotonicNowNs();
  frame.arrival_t_ns =
      rate_ > 0.0 ? std::max(now_ns, static_cast<TimeNs>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                                             set_due_.time_since_epoch()).count()))
                  : now_ns;
  return GrabStatus::kFrame;
}

}  // namespace fingertrack
