#include "fingertrack/daemon/config.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <variant>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/core/yaml_file.hpp"
#include "fingertrack/sim/scenario.hpp"

namespace fingertrack {
namespace {

using FieldRef = std::variant<double*, int*, std::int64_t*, std::uint64_t*, std::string*,
                              std::optional<double>*, std::optional<int>*,
                              std::optional<std::string>*>;

struct Field {
  std::string key;
  FieldRef ref;
  const char* doc;
};

/// Every configurable value, once: loading, printing and the documentation follow this list.
std::vector<Field> fields(DaemonConfig& c) {
  ReconstructionOptions& r = c.tracker.reconstruction;
  FilterOptions& f = c.tracker.filter;
  return {
      {"source.spec", &c.source, "sim[:SCENARIO] | replay:DIR | blobs:FILE | aravis:CAM0,CAM1 | v4l2:/dev/videoA,/dev/videoB"},
      {"source.sim.scenario", &c.sim.scenario, "simulated motion (fingertrack-sim list); the script repeats endlessly"},
      {"source.sim.fps_hz", &c.sim.fps_hz, "simulated frame rate; 0 keeps the scenario's (120)"},
      {"source.sim.rate", &c.sim.rate, "0 = as fast as possible, 1 = real time"},
      {"source.sim.max_frames", &c.sim.max_frames, "stop after this many frame sets; 0 = endless"},
      {"source.sim.prerender_frames", &c.sim.prerender_frames, "render this many sets at start and loop them (latency benchmark); 0 = render live"},
      {"source.sim.seed", &c.sim.seed, "random seed; 0 keeps the scenario's"},
      {"source.replay.rate", &c.replay_rate, "0 = as fast as possible, 1 = real time"},
      {"source.aravis.width_px", &c.aravis.width_px, "image width to set; unset = the camera's"},
      {"source.aravis.height_px", &c.aravis.height_px, "image height to set; unset = the camera's"},
      {"source.aravis.pixel_format", &c.aravis.pixel_format, "Mono8 | Mono10 | Mono12 | Mono14 | Mono16 (wider formats keep their top 8 bits)"},
      {"source.aravis.exposure_us", &c.aravis.exposure_us, "ExposureTime, µs (turns ExposureAuto off)"},
      {"source.aravis.gain_db", &c.aravis.gain_db, "Gain in the camera's unit (dB for Gain, steps for GainRaw)"},
      {"source.aravis.frame_rate_hz", &c.aravis.frame_rate_hz, "AcquisitionFrameRate in free run, Hz"},
      {"source.aravis.trigger", &c.aravis_trigger, "free_run | software | \"line:N\" (quoted; a hardware-synchronised rig)"},
      {"source.aravis.software_trigger_hz", &c.aravis_software_trigger_hz, "with trigger: software, the daemon triggers every camera at this rate, Hz"},
      {"source.aravis.buffer_count", &c.aravis.buffer_count, "stream buffers per camera"},
      {"source.aravis.packet_size_bytes", &c.aravis.packet_size_bytes, "GevSCPSPacketSize (jumbo frames: 8000 and more)"},
      {"source.aravis.probe_after_ms", &c.aravis.probe_after_ms, "a GigE camera silent this long is asked (a GVCP register read) whether it is still there, ms; 0 = Aravis's heartbeat alone (about 6 s)"},
      {"source.aravis.probe_timeout_ms", &c.aravis.probe_timeout_ms, "how long each ask waits for the camera's answer, ms"},
      {"source.aravis.probe_attempts", &c.aravis.probe_attempts, "asks unanswered before a silent camera is lost"},
      {"source.v4l2.width_px", &c.v4l2.width_px, "frame width to request; 0 = the driver's"},
      {"source.v4l2.height_px", &c.v4l2.height_px, "frame height to request; 0 = the driver's"},
      {"source.v4l2.pixel_format", &c.v4l2.pixel_format, "GREY | Y16 | YUYV; empty = the driver's, else the first of these offered"},
      {"source.v4l2.buffer_count", &c.v4l2.buffer_count, "mmap buffers to ask the driver for"},
      {"source.v4l2.exposure_us", &c.v4l2.exposure_us, "V4L2_CID_EXPOSURE_ABSOLUTE to set, µs; 0 = the driver's"},
      {"source.v4l2.frame_rate_hz", &c.v4l2.frame_rate_hz, "VIDIOC_S_PARM frame rate, Hz; 0 = the driver's"},
      {"rig.calibration_file", &c.calibration_file, "stereo calibration; empty = the simulated rig (sim) or DIR/calibration.yaml (replay)"},
      {"glove.file", &c.glove_file, "glove file (lengths, id, handedness); empty = the default glove or DIR/glove.yaml (replay)"},
      {"lcm.url", &c.lcm_url, "LCM URL; ttl=0 keeps multicast on this host, file://out.lcmlog?mode=w writes a log"},
      {"lcm.status_rate_hz", &c.status_rate_hz, "FINGERTRACK_STATUS rate (also sent at once on any state change), Hz, ≥ 1"},
      {"lcm.debug_image_rate_hz", &c.debug_image_rate_hz, "FINGERTRACK_DEBUG_IMAGE rate, Hz; 0 = off"},
      {"lcm.debug_image_downsample", &c.debug_image_downsample, "debug images are shrunk by this factor per side"},
      {"pipeline.pair_tolerance_ms", &c.pair_tolerance_ms, "stereo pairing tolerance, ms; 0 = min(1/4 frame period, 2 ms)"},
      {"pipeline.pair_clock", &c.pair_clock, "host | device: pair by host-mapped times, or by the cameras' own clock when they share one (PTP, the virtual rig)"},
      {"pipeline.queue_capacity", &c.queue_capacity, "frame sets waiting for tracking (live sources); the oldest is dropped when full"},
      {"pipeline.grab_timeout_ms", &c.grab_timeout_ms, "capture threads wake up this often to check for shutdown, ms"},
      {"pipeline.stall_periods", &c.stall_periods, "a camera without a frame for this many frame periods (and stall_min_ms) is stalled"},
      {"pipeline.stall_min_ms", &c.stall_min_ms, "the shortest silence that counts as a stall, ms"},
      {"pipeline.reconnect_initial_ms", &c.reconnect_initial_ms, "a lost camera is reopened after this long, then at doubling intervals, ms"},
      {"pipeline.reconnect_max_ms", &c.reconnect_max_ms, "the longest interval between two attempts to reopen a lost camera, ms"},
      {"pipeline.devices_lost_exit_ms", &c.devices_lost_exit_ms, "exit 1 once every camera has been lost this long at once, ms; 0 = at once"},
      {"pipeline.mask_learn_s", &c.mask_learn_s, "learn static reflections for this long at start while no glove is seen, s; 0 = off"},
      {"pipeline.mask_file", &c.mask_file, "where the static-reflection mask is saved (and loaded from when it exists)"},
      {"pipeline.record_file", &c.record_file, "LCM log of the blobs of every frame set plus the outputs (blobs:FILE replays it)"},
      {"pipeline.run_seconds", &c.run_seconds, "stop after this long, s; 0 = until a signal or the end of the data"},
      {"tracker.image_association_px", &c.tracker.image_association_px, "a blob this close to a marker's predicted pixel is its single-camera observation"},
      {"tracker.reconstruction.segment.threshold", &r.segment.threshold, "8-bit threshold of marker pixels (DN)"},
      {"tracker.reconstruction.segment.min_area_px", &r.segment.min_area_px, "smaller blobs are noise"},
      {"tracker.reconstruction.segment.max_area_px", &r.segment.max_area_px, "larger blobs are not markers"},
      {"tracker.reconstruction.segment.max_elongation", &r.segment.max_elongation, "major/minor axis ratio above which a blob is not a ball"},
      {"tracker.reconstruction.segment.min_fill", &r.segment.min_fill, "area / bounding box below which a blob is not a ball"},
      {"tracker.reconstruction.epipolar.band_px", &r.epipolar.band_px, "half-width of the epipolar band a partner blob must lie in, px"},
      {"tracker.reconstruction.epipolar.min_depth", &r.epipolar.min_depth, "candidates nearer than this are rejected, m"},
      {"tracker.reconstruction.epipolar.max_depth", &r.epipolar.max_depth, "candidates farther than this are rejected, m"},
      {"tracker.reconstruction.epipolar.max_reprojection_px", &r.epipolar.max_reprojection_px, "largest reprojection error of a triangulated candidate, px"},
      {"tracker.reconstruction.matcher.length_tolerance", &r.matcher.length_tolerance, "link-length tolerance of the sphere chain, m"},
      {"tracker.reconstruction.matcher.planarity_tolerance", &r.matcher.planarity_tolerance, "distance of p3 from the finger plane, m"},
      {"tracker.reconstruction.matcher.convexity_tolerance", &r.matcher.convexity_tolerance, "tolerance of the bend direction, rad"},
      {"tracker.reconstruction.matcher.max_bend", &r.matcher.max_bend, "largest joint angle, rad"},
      {"tracker.reconstruction.matcher.prior_gate", &r.matcher.prior_gate, "a candidate farther than this from the predicted marker is not it, m"},
      {"tracker.reconstruction.matcher.min_partial_markers", &r.matcher.min_partial_markers, "fewest identified markers of a partial chain"},
      {"tracker.filter.marker_sigma", &f.marker_sigma, "σ per coordinate of a triangulated marker, m"},
      {"tracker.filter.image_sigma_px", &f.image_sigma_px, "σ per coordinate of a single-camera blob centroid, px"},
      {"tracker.filter.joint_constraint_ratio", &f.joint_constraint_ratio, "the biological constraint β ≈ ratio · α"},
      {"tracker.filter.joint_constraint_sigma_deg", &f.joint_constraint_sigma_deg, "σ of that constraint, degrees"},
      {"tracker.filter.gate_probability", &f.gate_probability, "probability inside each chi-square gate"},
      {"tracker.filter.lost_after_s", &f.lost_after_s, "the track is LOST after this long without an accepted measurement, s"},
      {"tracker.filter.max_consecutive_rejected_steps", &f.max_consecutive_rejected_steps, "reset after this many steps whose measurements were all rejected"},
      {"tracker.filter.prediction_horizon_s", &f.prediction_horizon_s, "FINGERTRACK_POSE_PREDICTED is this far ahead (latency compensation), s"},
      {"tracker.filter.process.jerk_noise", &f.process.jerk_noise, "white jerk density of the constant-acceleration model, m/s³/√Hz"},
      {"tracker.filter.process.angular_acceleration_noise", &f.process.angular_acceleration_noise, "white angular acceleration density, rad/s²/√Hz"},
      {"tracker.filter.process.joint_acceleration_noise", &f.process.joint_acceleration_noise, "white joint acceleration density, rad/s²/√Hz"},
      {"tracker.filter.process.joint_rate_noise", &f.process.joint_rate_noise, "joint rate random walk density, rad/s/√Hz"},
      {"tracker.grab.grab_threshold_deg", &c.tracker.grab.grab_threshold_deg, "α at or above which a grab starts (after the dwell), degrees"},
      {"tracker.grab.release_threshold_deg", &c.tracker.grab.release_threshold_deg, "α at or below which it ends (after the dwell), degrees"},
      {"tracker.grab.min_dwell_s", &c.tracker.grab.min_dwell_s, "α must stay past a threshold this long before the event, s"},
  };
}

std::vector<std::string> split(const std::string& text, char separator) {
  std::vector<std::string> parts;
  std::stringstream in(text);
  for (std::string part; std::getline(in, part, separator);) parts.push_back(part);
  return parts;
}

std::vector<std::string> splitKey(const std::string& key) { return split(key, '.'); }

std::int64_t wholeNumber(const YamlMap& map, const std::string& key, double minimum) {
  const double value = map.number(key);
  if (!(value == std::floor(value)) || value < minimum || value > 9.0e18)
    map.fail(key, formatValue(value), "must be a whole number ≥ " + formatValue(minimum));
  return static_cast<std::int64_t>(value);
}

void read(const YamlMap& map, const std::string& leaf, const FieldRef& ref) {
  std::visit(
      [&](auto* target) {
        using T = std::remove_pointer_t<decltype(target)>;
        if constexpr (std::is_same_v<T, double>) *target = map.number(leaf);
        if constexpr (std::is_same_v<T, int>) *target = map.integer(leaf);
        if constexpr (std::is_same_v<T, std::int64_t>) *target = wholeNumber(map, leaf, 0);
        if constexpr (std::is_same_v<T, std::uint64_t>)
          *target = static_cast<std::uint64_t>(wholeNumber(map, leaf, 0));
        if constexpr (std::is_same_v<T, std::string>) *target = map.text(leaf);
        if constexpr (std::is_same_v<T, std::optional<double>>) *target = map.number(leaf);
        if constexpr (std::is_same_v<T, std::optional<int>>) *target = map.integer(leaf);
        if constexpr (std::is_same_v<T, std::optional<std::string>>) *target = map.text(leaf);
      },
      ref);
}

std::string printedValue(const std::string& value) { return "\"" + value + "\""; }
std::string printedValue(double value) { return formatValue(value); }
template <class Integer>
std::string printedValue(Integer value) { return std::to_string(value); }

/// The value as YAML, or nothing for an optional that is unset.
std::optional<std::string> printed(const FieldRef& ref) {
  return std::visit(
      [](auto* value) -> std::optional<std::string> {
        using T = std::remove_pointer_t<decltype(value)>;
        if constexpr (std::is_same_v<T, std::optional<double>> ||
                      std::is_same_v<T, std::optional<int>> ||
                      std::is_same_v<T, std::optional<std::string>>) {
          if (!value->has_value()) return std::nullopt;
          return printedValue(**value);
        } else {
          return printedValue(*value);
        }
      },
      ref);
}

const std::vector<std::string>& sourceKinds() {
  static const std::vector<std::string> kinds{"sim", "replay", "blobs", "aravis", "v4l2"};
  return kinds;
}

}  // namespace

std::vector<std::string> SourceSpec::items() const { return split(argument, ','); }

SourceSpec parseSourceSpec(const std::string& spec) {
  const auto colon = spec.find(':');
  SourceSpec parsed{spec.substr(0, colon), colon == std::string::npos ? "" : spec.substr(colon + 1)};
  const auto& kinds = sourceKinds();
  if (std::find(kinds.begin(), kinds.end(), parsed.kind) == kinds.end())
    throw InputError("--source", "source.spec", spec,
                     "must be sim, replay:DIR, blobs:FILE, aravis:CAM0,CAM1 or v4l2:/dev/videoA,/dev/videoB");
  if (parsed.kind != "sim" && parsed.argument.empty())
    throw InputError("--source", "source.spec", spec, parsed.kind + ": needs its argument after the colon");
  return parsed;
}

Violations DaemonConfig::validate() const {
  Checks checks;
  try {
    parseSourceSpec(source);
  } catch (const InputError& error) {
    checks.require(false, "source.spec", source, error.rule());
  }
  checks.inRange("source.replay.rate", replay_rate, 0.0, 1000.0);
  checks.require(lcm_url.find("://") != std::string::npos, "lcm.url", lcm_url,
                 "must be an LCM URL such as udpm://239.255.76.67:7667?ttl=0 or file://out.lcmlog?mode=w");
  // At least 1 Hz: the status message is how a renderer learns the tracker is alive.
  checks.inRange("lcm.status_rate_hz", status_rate_hz, 1.0, 1000.0);
  checks.inRange("lcm.debug_image_rate_hz", debug_image_rate_hz, 0.0, 60.0);
  checks.inRange("lcm.debug_image_downsample", debug_image_downsample, 1, 64);
  checks.inRange("pipeline.pair_tolerance_ms", pair_tolerance_ms, 0.0, 1000.0);
  checks.oneOf("pipeline.pair_clock", pair_clock, {"host", "device"});
  checks.inRange("pipeline.queue_capacity", queue_capacity, 1, 1024);
  checks.inRange("pipeline.grab_timeout_ms", grab_timeout_ms, 1.0, 10000.0);
  checks.inRange("pipeline.stall_periods", stall_periods, 1.0, 1000.0);
  checks.inRange("pipeline.stall_min_ms", stall_min_ms, 1.0, 60000.0);
  checks.inRange("pipeline.reconnect_initial_ms", reconnect_initial_ms, 1.0, 60000.0);
  checks.inRange("pipeline.reconnect_max_ms", reconnect_max_ms, 1.0, 600000.0);
  checks.require(reconnect_max_ms >= reconnect_initial_ms, "pipeline.reconnect_max_ms",
                 formatValue(reconnect_max_ms), "must be ≥ pipeline.reconnect_initial_ms (" +
                 formatValue(reconnect_initial_ms) + ")");
  checks.inRange("pipeline.devices_lost_exit_ms", devices_lost_exit_ms, 0.0, 1e9);
  checks.inRange("pipeline.mask_learn_s", mask_learn_s, 0.0, 600.0);
  checks.inRange("pipeline.run_seconds", run_seconds, 0.0, 1e9);
  checks.require(!aravis_trigger || parseAravisTrigger(*aravis_trigger).has_value(),
                 "source.aravis.trigger", aravis_trigger.value_or(""),
                 "must be free_run, software or \"line:N\" (quote it in YAML)");
  checks.inRange("source.aravis.software_trigger_hz", aravis_software_trigger_hz, 0.0, 10000.0);
  checks.require(!(aravis_trigger && *aravis_trigger == "software") || aravis_software_trigger_hz > 0,
                 "source.aravis.software_trigger_hz", formatValue(aravis_software_trigger_hz),
                 "must be > 0 with trigger: software (the daemon fires the trigger)");
  const std::vector<std::string> scenarios = sim::scenarioNames();
  checks.oneOf("source.sim.scenario", sim.scenario, scenarios);
  if (source.rfind("sim:", 0) == 0)
    checks.require(std::find(scenarios.begin(), scenarios.end(), source.substr(4)) != scenarios.end(),
                   "source.spec", source, "sim:SCENARIO must name one of " + joinWithCommas(scenarios));
  Violations all = checks.take();
  appendPrefixed(all, aravis.validate(), "source.aravis.");
  appendPrefixed(all, v4l2.validate(), "source.v4l2.");
  appendPrefixed(all, sim.validate(), "source.sim.");
  appendPrefixed(all, tracker.validate(), "tracker.");
  return all;
}

DaemonConfig loadDaemonConfig(const std::string& path) {
  DaemonConfig config;
  const YamlMap root = YamlMap::openFile(path);
  for (const Field& field : fields(config)) {
    const std::vector<std::string> parts = splitKey(field.key);
    std::optional<YamlMap> map = root;
    for (std::size_t i = 0; map && i + 1 < parts.size(); ++i) map = map->optionalMap(parts[i]);
    if (map && map->has(parts.back())) read(*map, parts.back(), field.ref);
  }
  root.rejectUnknownKeys();
  throwIfInvalid(path, config.validate());
  return config;
}

std::string effectiveConfigYaml(const DaemonConfig& config) {
  DaemonConfig copy = config;
  std::string out = "%YAML:1.0\n---\n";
  std::vector<std::string> open;
  for (const Field& field : fields(copy)) {
    const std::vector<std::string> parts = splitKey(field.key);
    std::size_t common = 0;
    while (common < open.size() && common + 1 < parts.size() && open[common] == parts[common])
      ++common;
    open.resize(common);
    for (std::size_t i = common; i + 1 < parts.size(); ++i) {
      out += std::string(2 * i, ' ') + parts[i] + ":\n";
      open.push_back(parts[i]);
    }
    const std::string indent(2 * (parts.size() - 1), ' ');
    const std::optional<std::string> value = printed(field.ref);
    out += indent + "# " + field.doc + "\n" + indent +
           (value ? parts.back() + ": " + *value : "# (unset) " + parts.back()) + "\n";
  }
  return out;
}

}  // namespace fingertrack
