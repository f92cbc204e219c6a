#pragma once
// fingertrackd's pipeline (docs/fingertrackd.md):
//   source → stereo pairing → tracker (segmentation … EKF, gesture) → publisher
// Live sources: one capture thread per camera → pairer → bounded drop-oldest queue → the
// tracking thread; LCM sends on the publisher's own thread, so the network never blocks
// tracking. Offline sources (sim, replay, blobs) run the same stages on the calling thread with
// the source's own clock and a synchronous publisher: a run is deterministic.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "fingertrack/capture/frame_source.hpp"
#include "fingertrack/daemon/config.hpp"

namespace fingertrack {

/// The frame source config.source names, configured from config (sim:SCENARIO overrides
/// source.sim.scenario); nullptr for blobs:FILE, which holds blobs, not frames. Not started.
/// Throws InputError for a bad spec or a source that cannot be opened.
std::unique_ptr<FrameSource> openSource(const DaemonConfig& config, int camera_count);

/// Why run() returned, mapped to the process exit code.
enum class DaemonExit {
  /// Signal, run_seconds reached, or the end of offline data.
  kStopped = 0,
  /// Every camera stayed lost for pipeline.devices_lost_exit_ms at the same time.
  kDevicesLost = 1,
};

/// Counters and timings of a run so far (FINGERTRACK_STATUS carries the same numbers).
struct DaemonStats {
  std::int64_t sets_tracked = 0;
  std::int64_t grab_events = 0;
  std::int64_t release_events = 0;
  /// Frame set complete in host memory → lcm_publish of its pose returned, microseconds.
  double latency_p50_us = 0.0;
  double latency_p99_us = 0.0;
  std::int64_t latency_samples = 0;
  /// Tracking of one set (segmentation to publish call), microseconds.
  double processing_p50_us = 0.0;
  double processing_p99_us = 0.0;
  std::int64_t messages_dropped = 0;
  /// Sets the live queue dropped because tracking fell behind, and frames the pairer dropped.
  std::int64_t sets_dropped = 0;
  std::int64_t frames_unpaired = 0;
  /// Frames read and discarded because every pooled frame was in use.
  std::int64_t pool_exhausted = 0;
};

/// Receives the opened source and returns the one the daemon reads: a test's fault injector
/// wraps the real source with it.
using SourceDecorator = std::function<std::unique_ptr<FrameSource>(std::unique_ptr<FrameSource>)>;

class Daemon {
 public:
  /// Loads calibration and glove, opens the source, the LCM URL(s) and the record log. Throws
  /// InputError for anything bad, before any of it is used.
  explicit Daemon(DaemonConfig config, const SourceDecorator& decorate = {});
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Runs until `stop` is set, the data ends, run_seconds pass or every camera stays lost for
  /// pipeline.devices_lost_exit_ms (a lost camera is reopened meanwhile, with backoff).
  /// `live_status` prints a one-line status to stdout about ten times a second.
  DaemonExit run(const std::atomic<bool>& stop, bool live_status);

  /// Safe to call while run() runs in another thread.
  DaemonStats stats() const;

  /// While run() runs, setting `flag` (e.g. from a SIGUSR1 handler) starts learning the static
  /// reflections again for pipeline.mask_learn_s (1 s when that is 0); run() clears it.
  void watchMaskRequests(std::atomic<bool>& flag);

  /// What the source resolved to, for the start-up log: "replay:DIR (2 cameras, offline)".
  std::string describeSource() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fingertrack
