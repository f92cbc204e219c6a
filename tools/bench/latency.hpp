#pragma once
// `fingertrack-bench latency` (issue 4): the real Daemon in-process on the simulated rig playing a
// pre-rendered ring of frame sets in real time, publishing over LCM udpm, with a subscriber
// thread reading every pose. Reports the daemon's own numbers (DaemonStats, which
// FINGERTRACK_STATUS carries too), the subscriber's, and a tracker-free baseline run the same way.
#include <cstdint>
#include <string>

#include "fingertrack/daemon/daemon.hpp"
#include "fingertrack/publish/lcm_publisher.hpp"

namespace fingertrack::bench {

struct LatencyOptions {
  std::string scenario = "chess";
  double fps_hz = 120.0;
  double seconds = 60.0;
  /// The tracker-free baseline run after the daemon run; 0 = none.
  double baseline_seconds = 10.0;
  /// Sets in the ring (2.6 MB each at 1280 × 1024 × 2 cameras).
  int prerender_frames = 240;
  std::string lcm_url = kDefaultLcmUrl;
  /// Only described in the report: the caller enters the namespace before any thread starts.
  bool private_netns = true;
};

/// p50 / p99 / max of a set of samples, microseconds.
struct Spread {
  double p50_us = 0.0;
  double p99_us = 0.0;
  double max_us = 0.0;
  std::int64_t samples = 0;
};

/// What a reader on FINGERTRACK_POSE / FINGERTRACK_STATUS saw.
struct SubscriberResult {
  std::int64_t poses_received = 0;
  /// Receive time (wall clock) − the pose's utime: from when the camera pair was due to a
  /// reader holding the message. Unlike the daemon's number it includes any lateness of the
  /// source when tracking fell behind, and the reader's own wake-up.
  Spread due_to_received;
  /// The last FINGERTRACK_STATUS received (the daemon sends one as it stops).
  std::int64_t status_messages = 0;
  double status_latency_p50_us = 0.0;
  double status_latency_p99_us = 0.0;
  double status_processing_p50_us = 0.0;
  double status_processing_p99_us = 0.0;
};

struct BaselineResult {
  double seconds = 0.0;
  std::int64_t sets = 0;
  /// Pair complete → lcm_publish returned, as the daemon measures it, for a loop that reads
  /// every pixel of the pair once and publishes a LOST pose through the same StepPublisher.
  PublisherStats publisher;
  SubscriberResult subscriber;
};

struct LatencyResult {
  LatencyOptions options;
  int width_px = 0;
  int height_px = 0;
  int cameras = 0;
  double load_average_1min = 0.0;
  std::int64_t sets_expected = 0;
  DaemonStats daemon;
  SubscriberResult subscriber;
  BaselineResult baseline;
  bool goal_met = false;
};

inline constexpr double kGoalP50Us = 1000.0;
inline constexpr double kGoalP99Us = 4000.0;

/// Throws InputError for bad options, and whatever the Daemon throws.
LatencyResult runLatency(const LatencyOptions& options);

std::string latencyTable(const LatencyResult& result);
/// One JSON object (no machine line: the caller adds it).
std::string latencyJson(const LatencyResult& result, const std::string& machine);
/// The "Latency" section's body for docs/benchmarks.md (without its heading).
std::string latencyMarkdown(const LatencyResult& result);

}  // namespace fingertrack::bench
