#pragma once
// fingertrackd's configuration (docs/fingertrackd.md lists every key): one YAML file, every key
// optional with the default below, unknown keys rejected, then command-line overrides, then one
// validation of the whole. Nothing is applied until all of it is valid.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "fingertrack/aravis/aravis_source.hpp"
#include "fingertrack/core/validation.hpp"
#include "fingertrack/pipeline/tracker.hpp"
#include "fingertrack/v4l2/v4l2_source.hpp"
#include "fingertrack/sources/sim_source.hpp"

namespace fingertrack {

struct DaemonConfig {
  /// sim[:SCENARIO] | replay:DIR | blobs:FILE | aravis:CAM0,CAM1 | v4l2:/dev/videoA,/dev/videoB
  std::string source = "sim";
  SimSourceOptions sim;
  /// replay: 0 = as fast as possible, 1 = real time.
  double replay_rate = 0.0;
  /// aravis: every unset setting stays as the camera has it.
  AravisOptions aravis;
  /// "free_run", "software" or "line:N"; unset keeps the camera's trigger setting.
  std::optional<std::string> aravis_trigger;
  /// With trigger software: the daemon fires the trigger of every camera at this rate, Hz (the
  /// same instant for all cameras, so their frames pair).
  double aravis_software_trigger_hz = 0.0;
  V4l2Options v4l2;

  /// Empty: the simulated rig for sim, DIR/calibration.yaml for replay:DIR.
  std::string calibration_file;
  /// Empty: the default glove for sim, DIR/glove.yaml for replay:DIR. The glove file also
  /// holds the glove's id and handedness.
  std::string glove_file;

  std::string lcm_url = "udpm://239.255.76.67:7667?ttl=0";
  /// FINGERTRACK_STATUS rate (it is also sent at once on every state change), Hz.
  double status_rate_hz = 1.0;
  /// FINGERTRACK_DEBUG_IMAGE rate; 0 = off.
  double debug_image_rate_hz = 0.0;
  int debug_image_downsample = 4;

  /// Stereo pairing tolerance; 0 = min(¼ frame period, 2 ms).
  double pair_tolerance_ms = 0.0;
  /// The timestamps stereo pairing compares: "host" (each camera's times mapped to the host
  /// clock) or "device" (the cameras' own, for cameras that share one clock: PTP, the virtual
  /// rig); docs/pairing.md, "Which clock".
  std::string pair_clock = "host";
  /// Frame sets waiting for the tracking thread (live sources); the oldest is dropped when full.
  int queue_capacity = 4;
  /// Capture threads give up waiting for a frame after this long and check for shutdown.
  double grab_timeout_ms = 100.0;
  /// A camera is stalled when no frame came for max(stall_periods frame periods, stall_min_ms);
  /// the status naming it goes out at once, and the filter coasts on prediction until it is back.
  double stall_periods = 3.0;
  double stall_min_ms = 30.0;
  /// A lost camera is reopened after reconnect_initial_ms, then at doubling intervals up to
  /// reconnect_max_ms, until it streams again or the daemon stops.
  double reconnect_initial_ms = 100.0;
  double reconnect_max_ms = 2000.0;
  /// The daemon exits 1 once every camera has been lost for this long at the same time (a
  /// supervisor may then restart it); 0 = as soon as every camera is lost.
  double devices_lost_exit_ms = 10000.0;

  /// Learn static reflections for this long at start while no glove is seen; 0 = off.
  double mask_learn_s = 0.0;
  /// Where the learned mask is saved (and loaded from when it exists); empty = not saved.
  std::string mask_file;

  /// LCM log of the blobs of every frame set plus the outputs; empty = off.
  std::string record_file;
  /// Stop after this long (0 = until the end of the data or a signal), seconds.
  double run_seconds = 0.0;

  TrackerOptions tracker;

  Violations validate() const;
};

/// A source spec split at its first colon: "replay:/data/run1" → {"replay", "/data/run1"}.
struct SourceSpec {
  std::string kind;
  std::string argument;
  /// The argument's comma-separated items: one per camera for aravis: and v4l2:.
  std::vector<std::string> items() const;
};
/// Throws InputError("--source", "source.spec", spec, rule) for an unknown kind or a missing
/// argument.
SourceSpec parseSourceSpec(const std::string& spec);

/// Reads `path` strictly over the defaults. Throws InputError(path, key, value, rule).
DaemonConfig loadDaemonConfig(const std::string& path);
/// The same keys as a YAML document, every value as it is in effect.
std::string effectiveConfigYaml(const DaemonConfig& config);

}  // namespace fingertrack
