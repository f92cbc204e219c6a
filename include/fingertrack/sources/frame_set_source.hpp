#pragma once
// Offline sources (the simulated rig, a replay directory) produce whole frame sets on the
// daemon's single tracking thread. Camera 0's grab() advances to the next set — paced to the
// host clock when rate > 0 — and camera k's grab() hands out image k of that set, so the stereo
// pairer downstream sees exactly what a live rig would deliver, deterministically.
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "fingertrack/capture/frame_source.hpp"

namespace fingertrack {

class FrameSetSource : public FrameSource {
 public:
  /// rate: 0 = as fast as possible, 1 = real time, r = r × real time.
  FrameSetSource(std::string name, int camera_count, double rate);
  ~FrameSetSource() override;

  int cameraCount() const override { return static_cast<int>(cameras_.size()); }
  CameraStream& camera(CameraIndex index) override;
  bool live() const override { return false; }
  void start() override;
  void stop() noexcept override;

  /// Sets handed out so far.
  std::int64_t setsDelivered() const { return sets_delivered_; }

 protected:
  struct SetInfo {
    std::int64_t sequence = 0;
    TimeNs t_ns = 0;
  };
  /// Loads the next set and points `images` (one per camera) at its images, which stay valid
  /// until the next call. False at the end of the data.
  virtual bool loadNextSet(std::vector<const Image*>& images, SetInfo& info) noexcept = 0;

 private:
  class Stream;
  GrabStatus grab(CameraIndex camera, CameraFrame& frame) noexcept;

  std::string name_;
  double rate_;
  std::vector<std::unique_ptr<Stream>> cameras_;
  std::vector<const Image*> current_;
  SetInfo info_;
  bool have_set_ = false;
  bool ended_ = false;
  bool stopped_ = false;
  std::int64_t sets_delivered_ = 0;
  TimeNs first_set_t_ns_ = 0;
  /// Paced: when the current set is due on the host's steady (CLOCK_MONOTONIC) clock.
  std::chrono::steady_clock::time_point set_due_;
  std::chrono::steady_clock::time_point first_set_host_;
};

}  // namespace fingertrack
