#pragma once
// `fingertrack-bench rig` (issue 6): the virtual GigE Vision rig (VirtualRig, docs/virtual_rig.md)
// served in this process on 127.0.0.1 and 127.0.0.2 of a private network namespace, the real
// Daemon on `aravis:FT_RIG0,FT_RIG1` publishing over udpm, and a subscriber thread reading every
// pose. Reports camera-side loss, pairs lost inside the daemon, pairing against the frames'
// device timestamps (the recorded blobs of both cameras carry the same served frame), and the
// latency from the device timestamp (the frame instant) to the pose's receipt.
#include <cstdint>
#include <string>

#include "fingertrack/rig/virtual_rig.hpp"

namespace fingertrack::bench {

struct RigBenchOptions {
  VirtualRigOptions rig;
  double seconds = 60.0;
};

struct RigCameraResult {
  /// Frame instants from the first served frame to the last, frames the rig filled, instants
  /// its serving thread missed.
  std::int64_t instants = 0;
  std::int64_t served = 0;
  std::int64_t missed_instants = 0;
  /// As the daemon's last FINGERTRACK_STATUS counts them.
  std::int64_t received = 0;
  std::int64_t dropped = 0;
  std::int64_t incomplete = 0;
  std::int64_t missing_packets = 0;
  int packet_size_bytes = 0;
  /// (instants − received) / instants, percent.
  double loss_pct = 0.0;
};

struct RigBenchResult {
  RigBenchOptions options;
  double load_average_1min = 0.0;
  double fps_served = 0.0;
  RigCameraResult cameras[2];
  /// Frames both cameras served, between the first and the last pose.
  std::int64_t pairable = 0;
  /// Of those, the ones no pose came for: lost inside the daemon (pairing, queue, pool).
  std::int64_t pairs_lost = 0;
  std::int64_t poses = 0;
  std::int64_t sets_dropped = 0;
  std::int64_t frames_unpaired = 0;
  std::int64_t pool_exhausted = 0;
  /// Recorded frame sets whose two frames are not the same served frame.
  std::int64_t sets_checked = 0;
  std::int64_t sets_mispaired = 0;
  /// Device timestamp (the frame instant, wall clock) → pose received, microseconds.
  double latency_p50_us = 0.0;
  double latency_p99_us = 0.0;
  double latency_max_us = 0.0;
  /// The daemon's own: pair complete → lcm_publish returned.
  double daemon_latency_p50_us = 0.0;
  double daemon_latency_p99_us = 0.0;
};

/// Call inside a private network namespace (127.0.0.2 is added to its lo here). Throws
/// InputError for bad options and whatever the rig or the Daemon throw.
RigBenchResult runRigBench(const RigBenchOptions& options);
std::string rigBenchTable(const RigBenchResult& result);
std::string rigBenchJson(const RigBenchResult& result, const std::string& machine);

}  // namespace fingertrack::bench
