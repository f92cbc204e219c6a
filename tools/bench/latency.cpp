#include "latency.hpp"

#include <lcm/lcm.h>
#include <stdlib.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>
#include <cstring>
#include <thread>
#include <vector>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/evaluation/accuracy.hpp"
#include "fingertrack/publish/messages.hpp"
#include "fingertrack/publish/step_publisher.hpp"
#include "fingertrack/sim/sim_rig.hpp"
#include "fingertrack/sources/sim_source.hpp"

namespace fingertrack::bench {
namespace {

Spread spread(std::vector<double> samples) {
  Spread s;
  s.samples = static_cast<std::int64_t>(samples.size());
  if (samples.empty()) return s;
  s.max_us = *std::max_element(samples.begin(), samples.end());
  const evaluation::Percentiles p = evaluation::percentiles(std::move(samples));
  s.p50_us = p.p50;
  s.p99_us = p.p99;
  return s;
}

TimeNs wallNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// Reads FINGERTRACK_POSE and FINGERTRACK_STATUS on a thread of its own for as long as it lives,
/// so every pose goes to a socket with a reader, as it does beside a renderer.
class Subscriber {
 public:
  Subscriber(const std::string& url, std::size_t expected_poses) {
    lcm_ = lcm_create(url.c_str());
    if (lcm_ == nullptr) throw InputError("--lcm-url", "lcm_url", url, "the subscriber cannot open it");
    due_to_received_us_.reserve(expected_poses + expected_poses / 8 + 16);
    lcm_subscription_t* poses = lcm_subscribe(lcm_, kPoseChannel, &Subscriber::onPose, this);
    lcm_subscription_t* status = lcm_subscribe(lcm_, kStatusChannel, &Subscriber::onStatus, this);
    // LCM drops beyond 30 queued messages by default; a loaded machine can delay the reader.
    lcm_subscription_set_queue_capacity(poses, 0);
    lcm_subscription_set_queue_capacity(status, 0);
    thread_ = std::thread([this] {
      while (!stop_.load()) lcm_handle_timeout(lcm_, 20);
    });
  }
  ~Subscriber() {
    stopReading();
    lcm_destroy(lcm_);
  }
  Subscriber(const Subscriber&) = delete;
  Subscriber& operator=(const Subscriber&) = delete;

  /// Gives what is still in flight a moment, then stops the thread; the results are complete.
  SubscriberResult finish() {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    stopReading();
    result_.poses_received = static_cast<std::int64_t>(due_to_received_us_.size());
    result_.due_to_received = spread(due_to_received_us_);
    return result_;
  }

 private:
  void stopReading() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }

  static void onPose(const lcm_recv_buf_t* buffer, const char*, void* user) {
    const TimeNs received_ns = wallNowNs();
    auto* self = static_cast<Subscriber*>(user);
    if (self->pose_.decode(buffer->data, 0, static_cast<int>(buffer->data_size)) < 0) return;
    self->due_to_received_us_.push_back(1e-3 * static_cast<double>(received_ns - self->pose_.utime * 1000));
  }

  static void onStatus(const lcm_recv_buf_t* buffer, const char*, void* user) {
    auto* self = static_cast<Subscriber*>(user);
    status_t status;
    if (status.decode(buffer->data, 0, static_cast<int>(buffer->data_size)) < 0) return;
    SubscriberResult& r = self->result_;
    ++r.status_messages;
    r.status_latency_p50_us = status.latency_p50_us;
    r.status_latency_p99_us = status.latency_p99_us;
    r.status_processing_p50_us = status.processing_p50_us;
    r.status_processing_p99_us = status.processing_p99_us;
  }

  lcm_t* lcm_ = nullptr;
  pose_t pose_{};
  std::vector<double> due_to_received_us_;
  SubscriberResult result_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

SimSourceOptions simOptions(const LatencyOptions& options, double seconds) {
  SimSourceOptions sim;
  sim.scenario = options.scenario;
  sim.fps_hz = options.fps_hz;
  sim.rate = 1.0;
  sim.prerender_frames = options.prerender_frames;
  // A set count, not a duration: the daemon's run_seconds would include rendering the ring.
  sim.max_frames = std::llround(seconds * options.fps_hz);
  return sim;
}

/// Touches every byte of an image, 8 at a time: a memory-bandwidth floor, not a compute one
/// (a byte-wise sum costs more than segmentation does).
std::uint64_t readEveryByte(const std::vector<std::uint8_t>& pixels) {
  std::uint64_t sum = 0;
  const std::size_t words = pixels.size() / sizeof(std::uint64_t);
  for (std::size_t i = 0; i < words; ++i) {
    std::uint64_t word;
    std::memcpy(&word, pixels.data() + i * sizeof word, sizeof word);
    sum += word;
  }
  for (std::size_t i = words * sizeof(std::uint64_t); i < pixels.size(); ++i) sum += pixels[i];
  return sum;
}

/// The daemon's offline loop without the tracker: the same source, the same copy into frames,
/// one read of every pixel (the least any tracker does) and the same StepPublisher, sending a
/// LOST pose with the same latency measurement. What is left is the machine: memory bandwidth,
/// scheduling, the kernel's loopback multicast.
BaselineResult runBaseline(const LatencyOptions& options) {
  BaselineResult result;
  result.seconds = options.baseline_seconds;
  SimSource source(simOptions(options, options.baseline_seconds));
  Subscriber subscriber(options.lcm_url, static_cast<std::size_t>(options.fps_hz * options.baseline_seconds));
  LcmPublisherOptions publish;
  publish.url = options.lcm_url;
  publish.threaded = false;
  LcmPublisher publisher(publish);
  StepPublisher steps(publisher, GloveModel{});
  const TrackStep no_glove;
  std::vector<CameraFrame> frames(static_cast<std::size_t>(source.cameraCount()));
  volatile std::uint64_t sink = 0;
  source.start();
  for (bool more = true; more;) {
    TimeNs complete_ns = 0;
    for (CameraIndex c = 0; c < source.cameraCount() && more; ++c) {
      CameraFrame& frame = frames[static_cast<std::size_t>(c)];
      more = source.camera(c).grab(frame, 0) == GrabStatus::kFrame;
      complete_ns = std::max(complete_ns, frame.arrival_t_ns);
    }
    if (!more) break;
    std::uint64_t sum = 0;
    for (const CameraFrame& frame : frames) sum += readEveryByte(frame.image.pixels);
    sink = sink + sum;
    steps.publish(no_glove, FrameMetadata{frames[0].t_ns, source.wallOffsetNs(), frames[0].sequence},
                  complete_ns);
    ++result.sets;
  }
  source.stop();
  result.publisher = publisher.stats();
  result.subscriber = subscriber.finish();
  return result;
}

std::string fixed(double value, int decimals = 0) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, value);
  return buffer;
}

std::string jsonNumber(double value) {
  if (!std::isfinite(value)) return "null";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.6g", value);
  return buffer;
}

using Fields = std::vector<std::pair<std::string, std::string>>;

std::string jsonObject(const Fields& fields, const std::string& indent) {
  std::string text = "{";
  for (std::size_t i = 0; i < fields.size(); ++i)
    text += (i ? ",\n" : "\n") + indent + "  \"" + fields[i].first + "\": " + fields[i].second;
  return text + "\n" + indent + "}";
}

/// Breaks prose into lines of at most `width` characters (bytes) at spaces.
std::string wrap(const std::string& text, std::size_t width) {
  std::string out, line, word;
  std::istringstream words(text);
  while (words >> word) {
    if (!line.empty() && line.size() + 1 + word.size() > width) {
      out += line + "\n";
      line.clear();
    }
    line += (line.empty() ? "" : " ") + word;
  }
  return out + line + "\n";
}

std::string quoted(const std::string& text) { return "\"" + text + "\""; }

Fields subscriberFields(const SubscriberResult& s) {
  return {{"poses_received", std::to_string(s.poses_received)},
          {"due_to_received_p50_us", jsonNumber(s.due_to_received.p50_us)},
          {"due_to_received_p99_us", jsonNumber(s.due_to_received.p99_us)},
          {"due_to_received_max_us", jsonNumber(s.due_to_received.max_us)},
          {"status_messages", std::to_string(s.status_messages)},
          {"status_latency_p50_us", jsonNumber(s.status_latency_p50_us)},
          {"status_latency_p99_us", jsonNumber(s.status_latency_p99_us)}};
}

/// | row | p50 | p99 | max | samples | for the people's table and the Markdown section alike.
std::string rows(const LatencyResult& r) {
  const auto row = [](const std::string& name, double p50, double p99, const std::string& max,
                      const std::string& samples) {
    return "| " + name + " | " + fixed(p50) + " | " + fixed(p99) + " | " + max + " | " + samples + " |\n";
  };
  const DaemonStats& d = r.daemon;
  const BaselineResult& b = r.baseline;
  // The daemon keeps the last latency_window values for its percentiles (processing likewise).
  const auto window = [](std::int64_t samples) {
    const std::int64_t kept = std::min<std::int64_t>(samples, LcmPublisherOptions{}.latency_window);
    return kept == samples ? std::to_string(samples) : "last " + std::to_string(kept) + " of " + std::to_string(samples);
  };
  std::string text =
      "| measurement | p50 µs | p99 µs | max µs | samples |\n|---|---|---|---|---|\n" +
      row("daemon: pair complete → lcm_publish returned", d.latency_p50_us, d.latency_p99_us, "–",
          window(d.latency_samples)) +
      row("daemon: processing (tracking + publish calls)", d.processing_p50_us, d.processing_p99_us, "–",
          window(d.sets_tracked)) +
      row("subscriber: pair due → pose received", r.subscriber.due_to_received.p50_us,
          r.subscriber.due_to_received.p99_us, fixed(r.subscriber.due_to_received.max_us),
          std::to_string(r.subscriber.poses_received));
  if (b.sets > 0) {
    text += row("baseline: pair complete → lcm_publish returned", b.publisher.latency_p50_us,
                b.publisher.latency_p99_us, "–", window(b.publisher.latency_samples)) +
            row("baseline subscriber: pair due → pose received", b.subscriber.due_to_received.p50_us,
                b.subscriber.due_to_received.p99_us, fixed(b.subscriber.due_to_received.max_us),
                std::to_string(b.subscriber.poses_received));
  }
  return text;
}

std::string countsLine(const LatencyResult& r) {
  const DaemonStats& d = r.daemon;
  return "Sets tracked " + std::to_string(d.sets_tracked) + " of " + std::to_string(r.sets_expected) +
         " expected; sets dropped " + std::to_string(d.sets_dropped) + ", frames unpaired " +
         std::to_string(d.frames_unpaired) + ", messages dropped " + std::to_string(d.messages_dropped) +
         "; poses received " + std::to_string(r.subscriber.poses_received) +
         "; FINGERTRACK_STATUS at the end: latency p50 / p99 " + fixed(r.subscriber.status_latency_p50_us) +
         " / " + fixed(r.subscriber.status_latency_p99_us) + " µs. Goal (p50 ≤ " + fixed(kGoalP50Us) +
         " µs, p99 ≤ " + fixed(kGoalP99Us) + " µs): " + (r.goal_met ? "met" : "NOT met") + ".\n";
}

}  // namespace

LatencyResult runLatency(const LatencyOptions& options) {
  if (!(options.seconds > 0.0 && options.seconds <= 3600.0))
    throw InputError("command line", "--seconds", jsonNumber(options.seconds), "must be in (0, 3600]");
  if (!(options.baseline_seconds >= 0.0 && options.baseline_seconds <= 3600.0))
    throw InputError("command line", "--baseline-seconds", jsonNumber(options.baseline_seconds),
                     "must be in [0, 3600]");
  if (options.prerender_frames < 1)
    throw InputError("command line", "--prerender-frames", std::to_string(options.prerender_frames),
                     "must be at least 1 (a ring, so that rendering does not compete with tracking)");
  LatencyResult result;
  result.options = options;
  const Rig rig = sim::makeRig();
  result.cameras = rig.cameraCount();
  result.width_px = rig.camera(0).model.width();
  result.height_px = rig.camera(0).model.height();
  double load[1] = {0.0};
  if (getloadavg(load, 1) == 1) result.load_average_1min = load[0];

  DaemonConfig config;
  config.source = "sim";
  config.sim = simOptions(options, options.seconds);
  config.lcm_url = options.lcm_url;
  result.sets_expected = config.sim.max_frames;
  {
    Daemon daemon(config);
    Subscriber subscriber(options.lcm_url, static_cast<std::size_t>(result.sets_expected));
    std::cerr << "latency: " << daemon.describeSource() << ", " << options.prerender_frames
              << " sets pre-rendered, " << options.seconds << " s at " << options.fps_hz << " fps ..."
              << std::flush;
    const std::atomic<bool> stop{false};
    daemon.run(stop, false);
    result.daemon = daemon.stats();
    result.subscriber = subscriber.finish();
    std::cerr << " " << result.daemon.sets_tracked << " sets\n";
  }
  result.goal_met = result.daemon.latency_samples > 0 && result.daemon.latency_p50_us <= kGoalP50Us &&
                    result.daemon.latency_p99_us <= kGoalP99Us;
  if (options.baseline_seconds > 0.0) {
    std::cerr << "latency: tracker-free baseline, " << options.baseline_seconds << " s ..." << std::flush;
    result.baseline = runBaseline(options);
    std::cerr << " " << result.baseline.sets << " sets\n";
  }
  return result;
}

std::string latencyTable(const LatencyResult& result) { return rows(result) + "\n" + countsLine(result); }

std::string latencyJson(const LatencyResult& r, const std::string& machine) {
  const DaemonStats& d = r.daemon;
  const BaselineResult& b = r.baseline;
  Fields baseline = {{"seconds", jsonNumber(b.seconds)},
                     {"sets", std::to_string(b.sets)},
                     {"latency_p50_us", jsonNumber(b.publisher.latency_p50_us)},
                     {"latency_p99_us", jsonNumber(b.publisher.latency_p99_us)},
                     {"latency_samples", std::to_string(b.publisher.latency_samples)}};
  for (auto& field : subscriberFields(b.subscriber)) baseline.push_back({"subscriber_" + field.first, field.second});
  const Fields top = {
      {"machine", quoted(machine)},
      {"load_average_1min", jsonNumber(r.load_average_1min)},
      {"scenario", quoted(r.options.scenario)},
      {"fps", jsonNumber(r.options.fps_hz)},
      {"width_px", std::to_string(r.width_px)},
      {"height_px", std::to_string(r.height_px)},
      {"cameras", std::to_string(r.cameras)},
      {"seconds", jsonNumber(r.options.seconds)},
      {"prerender_frames", std::to_string(r.options.prerender_frames)},
      {"lcm_url", quoted(r.options.lcm_url)},
      {"daemon", jsonObject({{"latency_p50_us", jsonNumber(d.latency_p50_us)},
                             {"latency_p99_us", jsonNumber(d.latency_p99_us)},
                             {"latency_samples", std::to_string(d.latency_samples)},
                             {"processing_p50_us", jsonNumber(d.processing_p50_us)},
                             {"processing_p99_us", jsonNumber(d.processing_p99_us)},
                             {"sets_tracked", std::to_string(d.sets_tracked)},
                             {"sets_expected", std::to_string(r.sets_expected)},
                             {"sets_dropped", std::to_string(d.sets_dropped)},
                             {"frames_unpaired", std::to_string(d.frames_unpaired)},
                             {"messages_dropped", std::to_string(d.messages_dropped)},
                             {"pool_exhausted", std::to_string(d.pool_exhausted)}},
                            "  ")},
      {"subscriber", jsonObject(subscriberFields(r.subscriber), "  ")},
      {"baseline", jsonObject(baseline, "  ")},
      {"goal_latency_p50_us", jsonNumber(kGoalP50Us)},
      {"goal_latency_p99_us", jsonNumber(kGoalP99Us)},
      {"goal_met", r.goal_met ? "true" : "false"}};
  return jsonObject(top, "") + "\n";
}

std::string latencyMarkdown(const LatencyResult& r) {
  const LatencyOptions& o = r.options;
  const std::string where = o.private_netns ? "in a private network namespace" : "in the host's network namespace";
  const std::string text =
      "`fingertrack-bench latency`: the real daemon in-process, source `sim` (scenario `" + o.scenario + "`, " +
      std::to_string(r.cameras) + " cameras of " + std::to_string(r.width_px) + " × " + std::to_string(r.height_px) +
      " px at " + fixed(o.fps_hz) + " fps, real time) playing a ring of " + std::to_string(o.prerender_frames) +
      " pre-rendered frame sets, so that rendering does not compete with tracking, for " + fixed(o.seconds) +
      " s; it publishes over LCM `" + o.lcm_url + "` " + where +
      ", where a subscriber thread reads every pose. The daemon's latency runs from the frame pair complete in "
      "host memory to `lcm_publish` of its pose returning: the numbers FINGERTRACK_STATUS carries, over its "
      "window of the last 4096 sets. The subscriber's runs from when the pair was due (the pose's `utime`) to "
      "the reader holding the message, over every pose. The baseline (" + fixed(r.baseline.seconds) +
      " s, right after) is the same loop without the tracker: the same source and copy into frames, one read "
      "of every pixel, the same publisher sending a LOST pose; what it shows is the machine. Load average "
      "(1 min) at the start: " + fixed(r.load_average_1min, 2) + ", on a machine shared with other jobs.";
  return wrap(text, 100) + "\n" + rows(r) + "\n" + wrap(countsLine(r), 100);
}

}  // namespace fingertrack::bench
