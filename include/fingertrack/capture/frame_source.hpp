#pragma once
// The seam between hardware and tracking (docs/fingertrackd.md, "Sources"). V4L2, Aravis, the
// simulated rig and the replay directory are peers behind FrameSource; everything after it
// (stereo pairing, tracking, publishing) is the same for all of them.
//
// A source has one CameraStream per camera, indexed as in the rig. Live sources are read by one
// capture thread per camera; offline sources (sim, replay) are read camera by camera on one
// thread with their own manual clock, so a run is deterministic.
#include <cstdint>
#include <string>

#include "fingertrack/core/image.hpp"
#include "fingertrack/core/types.hpp"

namespace fingertrack {

/// A device_t_ns value meaning the device gave no timestamp of its own.
inline constexpr std::int64_t kNoDeviceTime = INT64_MIN;

/// One frame of one camera. The image is owned and its memory reused from frame to frame, so a
/// CameraFrame kept in a pool costs no allocation per frame once it has seen the image size.
struct CameraFrame {
  CameraIndex camera = 0;
  /// The source's own frame number: the replay index, the GVSP block id, the V4L2 sequence.
  std::int64_t sequence = 0;
  /// Mid-exposure time on the run's clock: host CLOCK_MONOTONIC for live sources (device
  /// timestamps mapped through ClockMapper), the replay's t_ns offline.
  TimeNs t_ns = 0;
  /// The device's raw timestamp in its own clock (ns), or kNoDeviceTime.
  std::int64_t device_t_ns = kNoDeviceTime;
  /// Host CLOCK_MONOTONIC when the frame was complete in host memory; latency is measured from
  /// the later of a pair's arrivals. Offline sources set it when they hand the frame out.
  TimeNs arrival_t_ns = 0;
  /// Frames lost by the device or driver right before this one (sequence gap).
  std::int64_t dropped_before = 0;
  /// 8-bit grey; 16-bit and YUYV sources convert (documented per source).
  Image image;
};

enum class GrabStatus {
  kFrame,
  /// No frame within the timeout; try again.
  kTimeout,
  /// An offline source has no more frames (the daemon exits 0).
  kEndOfData,
  /// The device went away (unplugged, ENODEV, stream error); the stream delivers nothing more
  /// until reconnect() succeeds.
  kDeviceLost,
};

const char* toString(GrabStatus status);

/// Host CLOCK_MONOTONIC now, ns: live t_ns and every latency measurement use this clock.
TimeNs monotonicNowNs() noexcept;
/// CLOCK_REALTIME − CLOCK_MONOTONIC now, ns (the wall offset of live sources), read between
/// two monotonic reads so that the pair is consistent.
TimeNs wallMinusMonotonicNs() noexcept;

/// Frame numbers across a reconnect. A camera that comes back numbers its frames from its own
/// start again; this goes on from the last number given out, advanced by the frame periods that
/// passed (the mean period from the device's start to its loss), as if it had kept exposing:
/// the offsets between the cameras' numbers, which the pairer checks for slips, stay as they
/// were. Those frames are not drops (nobody captured them) and are not counted as such.
class SequenceContinuation {
 public:
  /// The number to give a frame that the device numbered `device_sequence`, at t_ns.
  std::int64_t next(std::int64_t device_sequence, TimeNs t_ns) noexcept;
  /// The device was reopened: its next frame starts a new count.
  void resume() noexcept { resumed_ = true; }

 private:
  bool resumed_ = false;
  bool have_last_ = false;
  std::int64_t offset_ = 0;
  std::int64_t last_ = 0;
  TimeNs last_t_ns_ = 0;
  // The first frame since the device (re)started.
  std::int64_t anchor_ = 0;
  TimeNs anchor_t_ns_ = 0;
};

/// Cumulative counters of one camera, for FINGERTRACK_STATUS.
struct CameraStats {
  std::int64_t frames = 0;
  /// Frames the device or driver lost (sequence gaps, GVSP block ids skipped).
  std::int64_t dropped = 0;
  /// Buffers that arrived damaged (incomplete, wrong size) and were discarded.
  std::int64_t incomplete = 0;
  /// GigE Vision: packets missing and resent, from the stream statistics (0 elsewhere).
  std::int64_t missing_packets = 0;
  std::int64_t resent_packets = 0;
};

/// One camera of a source. After FrameSource::start(), grab() and stats() never throw and
/// grab() allocates nothing once the frame's image has the camera's size.
class CameraStream {
 public:
  virtual ~CameraStream() = default;
  /// Waits up to timeout_ns for the next frame and fills `frame` (reusing its memory).
  virtual GrabStatus grab(CameraFrame& frame, TimeNs timeout_ns) noexcept = 0;
  virtual CameraStats stats() const noexcept = 0;
  /// For logs and status: "sim:0", "aravis:Fake_0 (127.0.0.1)", "v4l2:/dev/video0".
  virtual std::string name() const = 0;
  /// After kDeviceLost: releases whatever the lost device still holds and opens it again with
  /// the settings start() applied; true when it streams again. False while the device is still
  /// absent or refuses (try again later), after stop(), and always for offline sources. Called
  /// from the camera's capture thread, never concurrently with its grab(); it may block for the
  /// device's own timeouts (a GigE camera that does not answer: about a second). Sequence
  /// numbers and stats() go on from where they were; frames missed while the device was away
  /// are not counted as dropped.
  virtual bool reconnect() noexcept = 0;
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  virtual int cameraCount() const = 0;
  virtual CameraStream& camera(CameraIndex index) = 0;
  /// True: one capture thread per camera, host time. False: one thread, the source's own clock.
  virtual bool live() const = 0;
  /// Wall clock minus the run's clock, ns: utime_us = (t_ns + wallOffsetNs()) / 1000. Live
  /// sources take it from the host at start; replay takes 0 so utime comes from frames.csv.
  virtual TimeNs wallOffsetNs() const = 0;
  /// Starts acquisition. Throws InputError (a camera that is not found, a feature it refuses)
  /// with the source spec as the file and the camera or feature as the key.
  virtual void start() = 0;
  /// Stops acquisition and releases the devices; idempotent, and safe while grab() waits in
  /// another thread (which then returns kTimeout or kDeviceLost).
  virtual void stop() noexcept = 0;
};

}  // namespace fingertrack
