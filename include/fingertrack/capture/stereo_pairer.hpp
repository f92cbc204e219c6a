#pragma once
// Stereo pairing by timestamp, in one place for every source (docs/pairing.md, "Stereo pairing
// and queues"). Frames of N cameras come in arrival order; a set of one frame per camera is
// emitted as soon as the oldest pending frames of all cameras agree within the tolerance, and a
// frame that can no longer find partners is dropped (released to the pool) and counted.
//
// Thread safety: push() may be called concurrently by one capture thread per camera (a mutex
// guards the pairer; under it push() only compares the waiting frames and counts). Offline, one thread pushes
// camera by camera and the result depends only on the frames, never on timing.
// Nothing allocates after construction.
#include <array>
#include <cstdint>
#include <mutex>

#include "fingertrack/capture/frame_pool.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack {

/// Which timestamps the pairer compares.
enum class PairClock {
  /// t_ns: each camera's times mapped to the host clock (ClockMapper). Works for any rig, but
  /// each camera's mapping carries its own unobservable transport latency, so cameras on
  /// different links can differ by a millisecond or more under load.
  kHost,
  /// device_t_ns: the cameras' own timestamps, for rigs whose cameras share one clock
  /// (PTP-synchronised GigE Vision cameras, the virtual rig). Exact whatever the host does;
  /// frames without a device timestamp cannot be paired and are counted in `no_device_time`.
  kDevice,
};

const char* toString(PairClock clock);

struct StereoPairerOptions {
  /// Cameras of the rig, 2..kMaxCameras; frames carry CameraIndex 0..camera_count-1.
  int camera_count = 2;
  PairClock pair_clock = PairClock::kHost;
  /// The cameras' frame period; 0: estimated from the frames (median interval per sequence
  /// step over the last frames of all cameras).
  TimeNs frame_period_ns = 0;
  /// Frames of one set differ by at most this; 0: min(¼ frame period, max_tolerance_ns), and
  /// max_tolerance_ns until the period is known. Below half a period no frame has two
  /// candidate partners, which is what lets a set go out without waiting for the next frame.
  TimeNs tolerance_ns = 0;
  TimeNs max_tolerance_ns = 2'000'000;
  /// Frames a camera may have waiting for partners; the oldest goes when one more arrives.
  int pending_per_camera = 4;
  /// Frames per camera over which skew and pairing success are averaged for desync.
  int desync_window_frames = 120;
  /// Desync when a camera's mean offset against camera 0 exceeds this fraction of the
  /// tolerance…
  double desync_skew_fraction = 0.5;
  /// …or when fewer than this fraction of the window's frames end up in sets.
  double min_paired_fraction = 0.5;
  /// Consecutive sets with the same new sequence offset that end a slip (docs/pairing.md).
  int slip_confirm_sets = 2;

  Violations validate() const;
};

struct PairingStatus {
  std::int64_t sets = 0;
  /// Per camera, cumulative: frames pushed, and frames dropped without a set (no partner, too
  /// many waiting, time going back, flushed at the end).
  std::array<std::int64_t, kMaxCameras> frames{};
  std::array<std::int64_t, kMaxCameras> dropped{};
  /// Frames refused because their camera index was out of range (released at once).
  std::int64_t invalid = 0;
  /// PairClock::kDevice: frames refused because they carry no device timestamp.
  std::int64_t no_device_time = 0;
  /// Per camera: times that went back or leapt ahead of the sequence (more than
  /// kMaxLeapPeriods periods beyond what the sequence step accounts for); the waiting frames of
  /// that camera are dropped.
  std::array<std::int64_t, kMaxCameras> time_jumps{};
  /// Per camera (camera 0 is 0): slips, i.e. sets whose frames agree in time but whose
  /// sequence numbers are offset differently from the sets before — a camera that skipped a
  /// trigger or stamped a frame with its neighbour's time. Such sets are held back (counted in
  /// `held_back`) until the new offset is confirmed by `slip_confirm_sets` sets in a row.
  std::array<std::int64_t, kMaxCameras> slips{};
  std::int64_t held_back = 0;
  /// 0 while unknown.
  TimeNs frame_period_ns = 0;
  TimeNs tolerance_ns = 0;
  /// From the last complete window: each camera's mean offset against camera 0 (camera 0 is
  /// 0), measured frame by frame and folded into ±½ period, so it is known even when no set
  /// forms; and the fraction of frames that went into sets.
  std::array<TimeNs, kMaxCameras> skew_ns{};
  double paired_fraction = 1.0;
  bool desync = false;
  /// Windows completed so far (0: desync and skew are not measured yet).
  std::int64_t windows = 0;
};

class StereoPairer {
 public:
  static constexpr int kMaxPending = 16;
  static constexpr int kPeriodSamples = 15;
  static constexpr int kMaxLeapPeriods = 4;

  /// Throws InputError("StereoPairerOptions", …) for invalid options. Dropped frames go back to
  /// `pool`, which must outlive the pairer.
  explicit StereoPairer(FramePool& pool, StereoPairerOptions options = {});

  /// Takes over `frame` (acquired from the pool). Returns true when it completed a set, which
  /// is then written to `completed` and belongs to the caller (release it to the pool after
  /// use). At most one set completes per frame.
  bool push(CameraFrame* frame, FrameSet& completed) noexcept;
  /// Drops every pending frame (end of data, shutdown), counted per camera.
  void flush() noexcept;
  PairingStatus status() const noexcept;
  const StereoPairerOptions& options() const noexcept { return options_; }

 private:
  struct Pending {
    std::array<CameraFrame*, kMaxPending> ring{};
    int head = 0;
    int size = 0;
    CameraFrame* front() const { return ring[static_cast<size_t>(head)]; }
    CameraFrame* back() const { return ring[static_cast<size_t>((head + size - 1) % kMaxPending)]; }
    CameraFrame* popFront();
    void pushBack(CameraFrame* frame);
  };

  TimeNs pairTime(const CameraFrame& frame) const noexcept;
  /// False when the set's sequence offsets show a slip that is not yet confirmed.
  bool sequencesAgree(const FrameSet& set);
  void dropFront(CameraIndex camera);
  void updatePeriod(const CameraFrame& frame);
  void measureSkew(const CameraFrame& frame);
  void finishWindowIfDue();
  TimeNs toleranceNs() const;
  /// False when the set was held back (a slip); its frames are then back in the pool.
  bool emit(FrameSet& completed);

  FramePool& pool_;
  StereoPairerOptions options_;
  mutable std::mutex mutex_;
  std::array<Pending, kMaxCameras> pending_{};
  PairingStatus status_;

  std::array<bool, kMaxCameras> has_last_{};
  std::array<TimeNs, kMaxCameras> last_t_{};
  std::array<std::int64_t, kMaxCameras> last_sequence_{};
  std::array<TimeNs, kPeriodSamples> intervals_{};
  int interval_count_ = 0;
  int interval_next_ = 0;
  TimeNs period_ns_ = 0;

  /// The current desync window.
  std::array<double, kMaxCameras> window_offset_sum_{};
  std::array<int, kMaxCameras> window_offset_count_{};
  std::int64_t window_frames_ = 0;
  std::int64_t window_sets_ = 0;

  /// Sequence offsets of cameras 1.. against camera 0 in the sets so far, and a candidate new
  /// offset with the sets in a row that showed it.
  bool have_offsets_ = false;
  std::array<std::int64_t, kMaxCameras> sequence_offset_{};
  std::array<std::int64_t, kMaxCameras> candidate_offset_{};
  int candidate_sets_ = 0;
};

}  // namespace fingertrack
