#include "fingertrack/daemon/daemon.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>

#include <spdlog/spdlog.h>

#include "fingertrack/aravis/aravis_source.hpp"
#include "fingertrack/capture/bounded_queue.hpp"
#include "fingertrack/capture/frame_pool.hpp"
#include "fingertrack/capture/sample_window.hpp"
#include "fingertrack/capture/stereo_pairer.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/daemon/service_notifier.hpp"
#include "fingertrack/publish/lcm_publisher.hpp"
#include "fingertrack/publish/messages.hpp"
#include "fingertrack/publish/recorded_blobs.hpp"
#include "fingertrack/publish/step_publisher.hpp"
#include "fingertrack/sim/sim_rig.hpp"
#include "fingertrack/sim/simulator.hpp"
#include "fingertrack/sources/replay_source.hpp"
#include "fingertrack/sources/sim_source.hpp"
#include "fingertrack/v4l2/v4l2_source.hpp"
#include "fingertrack/vision/static_mask.hpp"

namespace fingertrack {

std::unique_ptr<FrameSource> openSource(const DaemonConfig& config, int camera_count) {
  const SourceSpec spec = parseSourceSpec(config.source);
  if (spec.kind == "sim") {
    SimSourceOptions options = config.sim;
    if (!spec.argument.empty()) options.scenario = spec.argument;
    return std::make_unique<SimSource>(options);
  }
  if (spec.kind == "replay") {
    ReplaySourceOptions options;
    options.rate = config.replay_rate;
    options.camera_count = camera_count;
    return std::make_unique<ReplaySource>(spec.argument, options);
  }
  if (spec.kind == "aravis") {
    AravisOptions options = config.aravis;
    if (config.aravis_trigger) options.trigger = parseAravisTrigger(*config.aravis_trigger);
    return openAravisSource(spec.items(), options);
  }
  if (spec.kind == "v4l2") return openV4l2Source(spec.items(), config.v4l2);
  return nullptr;
}

struct Daemon::Impl {
  DaemonConfig config;
  SourceSpec spec;
  Rig rig;
  GloveModel glove;
  std::unique_ptr<FrameSource> source;
  std::unique_ptr<Tracker> tracker;
  std::unique_ptr<LcmPublisher> publisher;
  std::unique_ptr<StepPublisher> step_publisher;
  std::unique_ptr<LcmPublisher> recorder;
  std::unique_ptr<StepPublisher> step_recorder;
  std::unique_ptr<CalibrationHealth> calibration_health;
  ServiceNotifier notifier;

  blobs_t blobs_message{};
  debug_image_t debug_image{};
  TimeNs next_debug_image_ns = 0;
  std::unique_ptr<StaticMaskLearner> mask_learner;
  /// Set when the cameras wait for a software trigger that the daemon fires.
  AravisSource* software_trigger = nullptr;
  std::atomic<bool>* mask_request = nullptr;
  status_t status_message{};
  std::vector<std::vector<Blob>> replay_blobs;
  std::vector<ImageView> views;
  std::array<std::int64_t, kMaxCameras> sequences{};

  mutable std::mutex processing_mutex;
  SampleWindow processing_us{4096};
  TrackingState last_state = TrackingState::kLost;
  std::atomic<std::int64_t> sets_tracked{0};
  std::atomic<std::int64_t> grabs{0};
  std::atomic<std::int64_t> releases{0};
  std::atomic<std::int64_t> sets_dropped{0};
  std::atomic<std::int64_t> frames_unpaired{0};
  TimeNs started_ns = 0;
  TimeNs next_status_ns = 0;
  TimeNs next_line_ns = 0;
  std::int64_t sets_at_last_line = 0;
  TimeNs last_line_ns = 0;
  double fps = 0.0;
  std::mutex lost_mutex;
  std::vector<bool> camera_lost;
  /// A loss not yet seen by updateCameraHealth: a camera reopened within one status period is
  /// still reported lost once, so that no loss is missing from the status messages.
  std::vector<bool> camera_loss_unreported;
  bool camera_state_changed = false;
  /// Since when every camera is lost at once (0: not all are); guarded by lost_mutex.
  TimeNs all_lost_since_ns = 0;
  /// Successful reconnects per camera, for FINGERTRACK_STATUS.
  std::array<std::atomic<std::int64_t>, kMaxCameras> reconnects{};
  /// name() of every camera, read once at start: a camera's own may change while it reconnects
  /// on its capture thread.
  std::vector<std::string> camera_names;
  std::atomic<std::int64_t> pool_exhausted{0};
  PairingStatus pairing;
  const TrackStep* last_step = nullptr;

  /// Per camera, the time of its latest frame on the run's clock (0: none yet) and its frame
  /// period; written by the capture threads (live), read by the tracking thread.
  std::array<std::atomic<TimeNs>, kMaxCameras> last_frame_ns{};
  std::array<std::atomic<TimeNs>, kMaxCameras> frame_period_ns{};
  /// Per camera, its intervals in a row longer than twice the period estimate; only its own
  /// capture thread touches its entry.
  std::array<int, kMaxCameras> long_intervals{};
  std::atomic<std::int64_t> camera0_sequence{0};
  /// Offline the run's clock is the source's: the newest frame time seen, from the first one.
  TimeNs source_now_ns = 0;
  TimeNs clock_start_ns = 0;
  std::vector<CameraHealth> camera_health;
  TimeNs last_step_t_ns = INT64_MIN;
  std::vector<std::vector<Blob>> no_blobs;

  Impl(DaemonConfig c, const SourceDecorator& decorate)
      : config(std::move(c)), spec(parseSourceSpec(config.source)) {
    std::string calibration = config.calibration_file;
    std::string glove_file = config.glove_file;
    if (spec.kind == "replay") {
      if (calibration.empty()) calibration = spec.argument + "/calibration.yaml";
      if (glove_file.empty() && std::filesystem::exists(spec.argument + "/glove.yaml"))
        glove_file = spec.argument + "/glove.yaml";
    }
    if (calibration.empty() && spec.kind != "sim")
      throw InputError("--calibration", "rig.calibration_file", "",
                       "is required for source " + spec.kind);
    rig = calibration.empty() ? sim::makeRig() : loadStereoCalibration(calibration);
    if (spec.kind == "blobs") checkBlobsLog();
    if (!glove_file.empty()) glove = loadGlove(glove_file);

    source = openSource(config, rig.cameraCount());
    if (source && decorate) source = decorate(std::move(source));
    if (auto* cameras = dynamic_cast<AravisSource*>(source.get()); cameras && config.aravis_trigger &&
        parseAravisTrigger(*config.aravis_trigger)->mode == AravisTrigger::Mode::kSoftware)
      software_trigger = cameras;
    // A scenario may tilt the simulated rig (wave); track with the rig it renders.
    if (auto* simulated = dynamic_cast<SimSource*>(source.get()); simulated && calibration.empty())
      rig = simulated->simulator().rig();
    tracker = std::make_unique<Tracker>(rig, glove, config.tracker);
    if (source && source->cameraCount() != rig.cameraCount())
      throw InputError(calibration.empty() ? "--calibration" : calibration, "cameras",
                       std::to_string(rig.cameraCount()),
                       "must match the source's " + std::to_string(source->cameraCount()) + " cameras");

    LcmPublisherOptions publish;
    publish.url = config.lcm_url;
    publish.threaded = live();
    publisher = openPublisher(publish, "lcm.url", config.lcm_url);
    step_publisher = std::make_unique<StepPublisher>(*publisher, glove);
    if (!config.record_file.empty()) {
      // liblcm prints its own complaint for a log it cannot create; check first.
      const std::filesystem::path parent = std::filesystem::absolute(config.record_file).parent_path();
      if (!std::filesystem::is_directory(parent))
        throw InputError("--record", "pipeline.record_file", config.record_file,
                         "its directory " + parent.string() + " does not exist");
      LcmPublisherOptions record;
      record.url = "file://" + config.record_file + "?mode=w";
      record.threaded = false;
      recorder = openPublisher(record, "pipeline.record_file", config.record_file);
      step_recorder = std::make_unique<StepPublisher>(*recorder, glove);
    }
    calibration_health = std::make_unique<CalibrationHealth>(glove);
    // Recorded blobs were masked when they were recorded; masking them again could only differ.
    if (config.mask_file.empty())
      if (const char* state = std::getenv("STATE_DIRECTORY"); state && *state)
        config.mask_file = std::string(state) + "/static_mask.yaml";
    if (spec.kind != "blobs") {
      if (!config.mask_file.empty() && std::filesystem::exists(config.mask_file))
        tracker->setStaticMask(loadStaticMask(config.mask_file));
      if (config.mask_learn_s > 0) startMaskLearning();
    }
    camera_lost.assign(static_cast<std::size_t>(rig.cameraCount()), false);
    camera_loss_unreported.assign(static_cast<std::size_t>(rig.cameraCount()), false);
    if (source) camera_health.assign(static_cast<std::size_t>(source->cameraCount()), CameraHealth{});
    no_blobs.assign(static_cast<std::size_t>(rig.cameraCount()), {});
  }

  bool live() const { return source && source->live(); }

  /// The publisher's own error names --lcm-url; this one names the setting that was wrong.
  static std::unique_ptr<LcmPublisher> openPublisher(const LcmPublisherOptions& options,
                                                     const std::string& key, const std::string& value) {
    try {
      return std::make_unique<LcmPublisher>(options);
    } catch (const InputError& error) {
      throw InputError(key == "lcm.url" ? "--lcm-url" : "--record", key, value, error.rule());
    }
  }

  /// A blobs: log must open, hold recorded blobs and every one of them whole, or the replay would
  /// end at once, silently, or stop half-way: every event is checked before anything starts.
  void checkBlobsLog() const {
    std::int64_t events = 0;
    try {
      events = RecordedBlobsLog(spec.argument).checkRemaining();
    } catch (const InputError& error) {
      // The file itself is named by the option; a broken event by the file, event and field.
      if (!error.key().empty()) throw;
      throw InputError("--source", "source.spec", config.source, error.rule());
    }
    if (events == 0)
      throw InputError("--source", "source.spec", config.source,
                       std::string("holds no ") + kBlobsChannel + " events (write one with --record)");
  }

  void startMaskLearning() {
    StaticMaskOptions options;
    if (config.mask_learn_s > 0) options.window_s = config.mask_learn_s;
    mask_learner = std::make_unique<StaticMaskLearner>(rig.cameraCount(), options);
    tracker->setStaticMask(StaticMask{});
    spdlog::info("learning static reflections for {} s while no glove is seen", options.window_s);
  }

  /// Frames without a glove teach the mask; once every camera has seen its window the mask is
  /// applied (and saved) for the rest of the run.
  void learnMask(const TrackStep& step, TimeNs t_ns) {
    if (!mask_learner) return;
    if (step.filter.state == TrackingState::kLost && step.reconstruction.chain.foundCount() == 0)
      for (CameraIndex c = 0; c < rig.cameraCount(); ++c)
        mask_learner->addFrame(c, t_ns, step.reconstruction.blobs[static_cast<std::size_t>(c)]);
    if (!mask_learner->complete()) return;
    StaticMask mask = mask_learner->result();
    mask_learner.reset();
    spdlog::info("static reflections masked: {} circles", mask.size());
    if (!config.mask_file.empty()) {
      try {
        saveStaticMask(config.mask_file, mask);
      } catch (const InputError& error) {
        spdlog::error("{}", error.what());
      }
    }
    tracker->setStaticMask(std::move(mask));
  }

  void publishDebugImages(const FrameSet& set, const TrackStep& step, const FrameMetadata& frame) noexcept {
    if (config.debug_image_rate_hz <= 0) return;
    const TimeNs now = monotonicNowNs();
    if (now < next_debug_image_ns) return;
    next_debug_image_ns = now + static_cast<TimeNs>(1e9 / config.debug_image_rate_hz);
    for (int c = 0; c < set.camera_count; ++c) {
      const auto camera = static_cast<std::size_t>(c);
      toDebugImage(set.frames[camera]->image.view(), c, config.debug_image_downsample,
                   step.reconstruction.blobs[camera], frame, debug_image);
      publisher->publish(kDebugImageChannel, debug_image);
    }
  }
  TimeNs wallOffset() const { return source ? source->wallOffsetNs() : 0; }

  /// Everything after pairing, shared by every source. Never throws.
  void track(TimeNs t_ns, std::int64_t sequence, TimeNs pair_complete_ns, TimeNs wall_offset_ns,
             const TrackStep& step) noexcept {
    const FrameMetadata frame{t_ns, wall_offset_ns, sequence};
    step_publisher->publish(step, frame, pair_complete_ns);
    if (recorder) {
      const auto cameras = static_cast<std::size_t>(rig.cameraCount());
      toBlobs(frame, step.reconstruction.blobs, std::span(sequences.data(), cameras), blobs_message);
      recorder->publish(kBlobsChannel, blobs_message);
      step_recorder->publish(step, frame, kNoPairTime);
    }
    grabs += step.grab.event.type == GrabEventType::kGrab ? 1 : 0;
    releases += step.grab.event.type == GrabEventType::kRelease ? 1 : 0;
    calibration_health->update(step.measurements);
    last_step_t_ns = t_ns;
  }

  void trackSet(const FrameSet& set) noexcept {
    const auto start = std::chrono::steady_clock::now();
    views.clear();
    for (int c = 0; c < set.camera_count; ++c) {
      views.push_back(set.frames[static_cast<std::size_t>(c)]->image.view());
      sequences[static_cast<std::size_t>(c)] = set.frames[static_cast<std::size_t>(c)]->sequence;
    }
    const TrackStep& step = tracker->process(set.t_ns, views);
    last_step = &step;
    track(set.t_ns, set.frames[0]->sequence, set.arrival_t_ns, wallOffset(), step);
    ++sets_tracked;
    publishDebugImages(set, step, FrameMetadata{set.t_ns, wallOffset(), set.frames[0]->sequence});
    learnMask(step, set.t_ns);
    const double processing = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
    std::lock_guard lock(processing_mutex);
    processing_us.add(processing);
    notifier.frameFlowed(monotonicNowNs());
  }

  void notePairing(const PairingStatus& status) {
    pairing = status;
    // Frames of sets held back on a sequence slip went into no set either.
    std::int64_t unpaired = status.held_back * rig.cameraCount();
    for (int c = 0; c < rig.cameraCount(); ++c) unpaired += status.dropped[static_cast<std::size_t>(c)];
    frames_unpaired = unpaired;
  }

  /// Every frame a camera delivers, before pairing. Live: on its capture thread.
  void noteFrame(CameraIndex camera, const CameraFrame& frame) noexcept {
    const auto c = static_cast<std::size_t>(camera);
    const TimeNs previous = last_frame_ns[c].load();
    if (previous != 0 && frame.t_ns > previous) {
      const TimeNs interval = (frame.t_ns - previous) / (1 + std::max<std::int64_t>(0, frame.dropped_before));
      const TimeNs period = frame_period_ns[c].load();
      // A stall's silence is not the frame rate: a much longer interval leaves the estimate
      // alone. Three in a row are the rate, though: the first interval of a stream may be a
      // fraction of a period (a camera's clock mapping still settling), and a 10 Hz camera
      // estimated at 5 ms would otherwise be called stalled between every two frames.
      const bool longer = period != 0 && interval > 2 * period;
      long_intervals[c] = longer ? long_intervals[c] + 1 : 0;
      if (period == 0 || long_intervals[c] >= 3) {
        frame_period_ns[c] = interval;
        long_intervals[c] = 0;
      } else if (!longer) {
        frame_period_ns[c] = period + (interval - period) / 8;
      }
    }
    last_frame_ns[c] = frame.t_ns;
    if (camera == 0) camera0_sequence = frame.sequence;
    if (!live()) {
      if (clock_start_ns == 0) clock_start_ns = frame.t_ns;
      source_now_ns = std::max(source_now_ns, frame.t_ns);
    }
  }

  /// Now on the run's clock: host CLOCK_MONOTONIC live, the source's clock offline.
  TimeNs runClockNs() const noexcept { return live() ? monotonicNowNs() : source_now_ns; }

  TimeNs stallAfterNs(std::size_t camera) const noexcept {
    const auto minimum = static_cast<TimeNs>(config.stall_min_ms * 1e6);
    return std::max(minimum, static_cast<TimeNs>(config.stall_periods * static_cast<double>(frame_period_ns[camera].load())));
  }

  /// True when any camera changed between streaming, stalled and lost.
  bool updateCameraHealth(TimeNs now) {
    bool changed = false;
    std::lock_guard lock(lost_mutex);
    for (std::size_t c = 0; c < camera_health.size(); ++c) {
      const TimeNs last = last_frame_ns[c].load();
      const TimeNs age = std::max<TimeNs>(0, now - (last != 0 ? last : clock_start_ns));
      const CameraState state = camera_lost[c] || camera_loss_unreported[c] ? CameraState::kLost
                                : age > stallAfterNs(c)                      ? CameraState::kStalled
                                                                             : CameraState::kStreaming;
      camera_loss_unreported[c] = false;
      if (state != camera_health[c].state) {
        changed = true;
        const std::string& name = camera_names[c];
        // Worded unlike the "camera N (NAME): device lost" line, which scripts wait for.
        if (state == CameraState::kStalled)
          spdlog::warn("camera {} stalled: {} sent no frame for {:.1f} ms", c, name, 1e-6 * static_cast<double>(age));
        else if (state == CameraState::kStreaming)
          spdlog::info("camera {} streams again: {}", c, name);
      }
      camera_health[c] = CameraHealth{state, age};
    }
    return changed;
  }

  /// While a camera is silent no frame set forms; the filter still steps, blind, at the frame
  /// rate, so the poses go from predicting to lost instead of stopping at the last good one.
  /// Once lost it stays quiet: a pose per frame set, plus the ones that announce the loss.
  void coastWhileSilent(TimeNs now) noexcept {
    const bool silent = std::any_of(camera_health.begin(), camera_health.end(),
                                    [](const CameraHealth& h) { return h.state != CameraState::kStreaming; });
    if (!silent || !last_step || last_step->filter.state == TrackingState::kLost) return;
    TimeNs period = 0;
    for (std::size_t c = 0; c < camera_health.size(); ++c)
      if (const TimeNs p = frame_period_ns[c].load(); p > 0 && (period == 0 || p < period)) period = p;
    if (period == 0) period = static_cast<TimeNs>(config.stall_min_ms * 1e6);
    // Half a period of slack: frame intervals jitter around the estimate.
    if (last_step_t_ns != INT64_MIN && now - last_step_t_ns < period / 2) return;
    const TrackStep& step = tracker->processBlobs(now, no_blobs);
    last_step = &step;
    track(now, camera0_sequence.load(), kNoPairTime, wallOffset(), step);
  }

  void periodic(const TrackStep* step, bool live_status) {
    if (mask_request && mask_request->exchange(false) && spec.kind != "blobs") startMaskLearning();
    const TimeNs now = monotonicNowNs();
    bool changed = false;
    if (source) {
      const TimeNs run_now = runClockNs();
      changed = updateCameraHealth(run_now);
      coastWhileSilent(run_now);
      step = last_step;
    }
    const TrackingState state = step ? step->filter.state : last_state;
    changed = changed || state != last_state;
    {
      std::lock_guard lock(lost_mutex);
      changed = changed || camera_state_changed;
      camera_state_changed = false;
    }
    last_state = state;
    updateFps(now);
    if (changed || now >= next_status_ns) {
      next_status_ns = now + static_cast<TimeNs>(1e9 / config.status_rate_hz);
      publishStatus(state);
    }
    if (live_status && now >= next_line_ns) {
      next_line_ns = now + 100'000'000;
      printStatusLine(now, step);
    }
  }

  /// Stamped on the run's clock, as the poses are, so that a status and a pose compare.
  void publishStatus(TrackingState state) {
    const TimeNs now = monotonicNowNs();
    TrackerStatus status;
    status.t_ns = now;
    status.wall_offset_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                std::chrono::system_clock::now().time_since_epoch()).count() - now;
    if (source && !live() && source_now_ns != 0) {
      status.t_ns = source_now_ns;
      status.wall_offset_ns = wallOffset();
    }
    status.source = config.source;
    status.uptime_s = 1e-9 * static_cast<double>(now - started_ns);
    if (source)
      for (CameraIndex c = 0; c < source->cameraCount(); ++c)
        status.cameras.push_back(source->camera(c).stats());
    status.camera_health = camera_health;
    for (std::size_t c = 0; c < status.camera_health.size(); ++c) {
      CameraHealth& health = status.camera_health[c];
      health.reconnects = c < reconnects.size() ? reconnects[c].load() : 0;
      health.sequence_slips = pairing.slips[c];
      health.time_jumps = pairing.time_jumps[c];
    }
    status.sets_held_back = pairing.held_back;
    status.filter = tracker->filter().counters();
    status.pairs_made = pairing.sets;
    status.pairs_unpaired = frames_unpaired;
    status.desync = pairing.desync;
    status.skew_ns = rig.cameraCount() > 1 ? pairing.skew_ns[1] : 0;
    status.tracking_state = state;
    {
      std::lock_guard lock(processing_mutex);
      status.processing_p50_us = processing_us.percentile(0.5);
      status.processing_p99_us = processing_us.percentile(0.99);
    }
    const PublisherStats published = publisher->stats();
    status.latency_p50_us = published.latency_p50_us;
    status.latency_p99_us = published.latency_p99_us;
    status.messages_dropped = published.dropped;
    status.link_length_residual_mm = calibration_health->residualRmsMm();
    status.calibration_ok = calibration_health->ok();
    toStatus(status, status_message);
    publisher->publish(kStatusChannel, status_message);
    if (recorder) recorder->publish(kStatusChannel, status_message);
    notifier.status(statusText(state, published));
  }

  std::string statusText(TrackingState state, const PublisherStats& published) const {
    char text[160];
    std::snprintf(text, sizeof text, "%s, %.0f fps, latency p50 %.2f ms p99 %.2f ms, %lld sets",
                  toString(state), fps, 1e-3 * published.latency_p50_us,
                  1e-3 * published.latency_p99_us, static_cast<long long>(sets_tracked.load()));
    return text;
  }

  /// Frame sets per second over the last ~0.1 s, for the status line and systemd's STATUS.
  void updateFps(TimeNs now) {
    if (now - last_line_ns < 100'000'000) return;
    if (last_line_ns != 0)
      fps = static_cast<double>(sets_tracked - sets_at_last_line) * 1e9 / static_cast<double>(now - last_line_ns);
    sets_at_last_line = sets_tracked;
    last_line_ns = now;
  }

  void printStatusLine(TimeNs now, const TrackStep* step) {
    const PublisherStats published = publisher->stats();
    char tip[96] = "no pose";
    if (step && step->filter.state != TrackingState::kLost) {
      const Vec3 p = step->filter.tip.translation();
      std::snprintf(tip, sizeof tip, "tip (%+7.1f %+7.1f %+7.1f) mm", 1e3 * p.x(), 1e3 * p.y(), 1e3 * p.z());
    }
    std::printf("\r%7.1f s %5.0f fps  latency %.2f/%.2f ms  %-10s %s  %s %3.0f %%  grabs %lld   ",
                1e-9 * static_cast<double>(now - started_ns), fps, 1e-3 * published.latency_p50_us,
                1e-3 * published.latency_p99_us, step ? toString(step->filter.state) : "lost", tip,
                step && step->grab.grabbing ? "GRAB" : "open", step ? 100.0 * step->grab.strength : 0.0,
                static_cast<long long>(grabs.load()));
    std::fflush(stdout);
  }

  bool timeUp(TimeNs now) const {
    return config.run_seconds > 0 && now - started_ns >= static_cast<TimeNs>(config.run_seconds * 1e9);
  }

  int poolCapacity() const {
    const int cameras = rig.cameraCount();
    // Frames waiting in the pairer, in the queue, in the tracker and in each capture thread.
    return cameras * (StereoPairerOptions{}.pending_per_camera + 2) + cameras * (config.queue_capacity + 1);
  }

  StereoPairerOptions pairerOptions() const {
    StereoPairerOptions options;
    options.camera_count = rig.cameraCount();
    options.tolerance_ns = static_cast<TimeNs>(config.pair_tolerance_ms * 1e6);
    options.pair_clock = config.pair_clock == "device" ? PairClock::kDevice : PairClock::kHost;
    return options;
  }

  DaemonExit runOffline(const std::atomic<bool>& stop, bool live_status) {
    FramePool pool(poolCapacity());
    StereoPairer pairer(pool, pairerOptions());
    FrameSet set;
    const TimeNs timeout = static_cast<TimeNs>(config.grab_timeout_ms * 1e6);
    bool end = false;
    while (!stop.load() && !end && !timeUp(monotonicNowNs())) {
      bool completed = false;
      for (CameraIndex c = 0; c < source->cameraCount() && !end; ++c) {
        CameraFrame* frame = pool.acquire();
        if (frame == nullptr) break;
        const GrabStatus status = source->camera(c).grab(*frame, timeout);
        if (status != GrabStatus::kFrame) {
          pool.release(frame);
          end = status == GrabStatus::kEndOfData || status == GrabStatus::kDeviceLost;
          continue;
        }
        noteFrame(c, *frame);
        completed = pairer.push(frame, set) || completed;
      }
      notePairing(pairer.status());
      if (completed) {
        trackSet(set);
        pool.release(set);
      }
      periodic(last_step, live_status);
    }
    pairer.flush();
    return DaemonExit::kStopped;
  }


  /// One capture thread per camera: grab into a pooled frame, pair, queue. The queue drops the
  /// oldest set when tracking falls behind, so a camera never waits for the tracker. A camera
  /// that goes away is reopened on this thread with backoff; the others stream on meanwhile and
  /// their frames go unpaired (counted by the pairer).
  void capture(CameraIndex camera, FramePool& pool, StereoPairer& pairer,
               BoundedQueue<FrameSet>& queue, const std::atomic<bool>& stop) noexcept {
    CameraStream& stream = source->camera(camera);
    const TimeNs timeout = static_cast<TimeNs>(config.grab_timeout_ms * 1e6);
    CameraFrame spare;
    FrameSet set;
    while (!stop.load()) {
      CameraFrame* frame = pool.acquire();
      // An exhausted pool means tracking holds everything; the frame is read and discarded so
      // the driver's buffers keep cycling.
      const GrabStatus status = stream.grab(frame ? *frame : spare, timeout);
      const bool gone = status == GrabStatus::kDeviceLost || status == GrabStatus::kEndOfData;
      if (frame == nullptr && !gone) {
        pool_exhausted.fetch_add(status == GrabStatus::kFrame ? 1 : 0);
        continue;
      }
      if (status == GrabStatus::kFrame) {
        noteFrame(camera, *frame);
        if (pairer.push(frame, set))
          if (std::optional<FrameSet> displaced = queue.push(set)) pool.release(*displaced);
        continue;
      }
      pool.release(frame);
      if (gone) {
        spdlog::error("camera {} ({}): {}", camera, camera_names[static_cast<std::size_t>(camera)], toString(status));
        setLost(camera, true);
        if (status == GrabStatus::kEndOfData || !reconnectWithBackoff(camera, stream, stop)) return;
        setLost(camera, false);
      }
    }
  }

  void setLost(CameraIndex camera, bool lost) noexcept {
    std::lock_guard lock(lost_mutex);
    camera_lost[static_cast<std::size_t>(camera)] = lost;
    if (lost) camera_loss_unreported[static_cast<std::size_t>(camera)] = true;
    camera_state_changed = true;
    const bool all = std::all_of(camera_lost.begin(), camera_lost.end(), [](bool l) { return l; });
    if (!all)
      all_lost_since_ns = 0;
    else if (all_lost_since_ns == 0)
      all_lost_since_ns = monotonicNowNs();
  }

  /// Reopens a lost camera after reconnect_initial_ms, then at doubling intervals up to
  /// reconnect_max_ms. False when `stop` came first.
  bool reconnectWithBackoff(CameraIndex camera, CameraStream& stream, const std::atomic<bool>& stop) noexcept {
    const auto c = static_cast<std::size_t>(camera);
    const TimeNs lost_ns = monotonicNowNs();
    const auto max_delay_ns = static_cast<TimeNs>(config.reconnect_max_ms * 1e6);
    auto delay_ns = static_cast<TimeNs>(config.reconnect_initial_ms * 1e6);
    for (int attempt = 1;; ++attempt) {
      // In slices, so that a long backoff never holds up a shutdown.
      for (const TimeNs until = monotonicNowNs() + delay_ns; monotonicNowNs() < until;) {
        if (stop.load()) return false;
        std::this_thread::sleep_for(std::chrono::nanoseconds(std::min<TimeNs>(until - monotonicNowNs(), 10'000'000)));
      }
      if (stop.load()) return false;
      if (stream.reconnect()) {
        const std::int64_t count = ++reconnects[c];
        spdlog::info("camera {} ({}): reconnected after {:.0f} ms, attempt {} (reconnect {})", camera,
                     camera_names[c], 1e-6 * static_cast<double>(monotonicNowNs() - lost_ns), attempt, count);
        return true;
      }
      delay_ns = std::min(2 * delay_ns, max_delay_ns);
    }
  }

  /// True once every camera has been lost for pipeline.devices_lost_exit_ms at the same time.
  bool camerasLostTooLong() {
    std::lock_guard lock(lost_mutex);
    return all_lost_since_ns != 0 &&
           monotonicNowNs() - all_lost_since_ns >= static_cast<TimeNs>(config.devices_lost_exit_ms * 1e6);
  }

  /// How long the tracking thread waits for a set before it looks at the cameras' health: a
  /// third of the shortest stall, so a stall is reported well within its own length.
  TimeNs healthCheckNs() const {
    return std::min<TimeNs>(100'000'000, static_cast<TimeNs>(config.stall_min_ms * 1e6 / 3));
  }

  DaemonExit runLive(const std::atomic<bool>& stop, bool live_status) {
    FramePool pool(poolCapacity());
    StereoPairer pairer(pool, pairerOptions());
    BoundedQueue<FrameSet> queue(static_cast<std::size_t>(config.queue_capacity));
    std::atomic<bool> stop_capture{false};
    std::vector<std::thread> threads;
    for (CameraIndex c = 0; c < source->cameraCount(); ++c)
      threads.emplace_back([&, c] { capture(c, pool, pairer, queue, stop_capture); });
    if (software_trigger)
      threads.emplace_back([&] {
        const auto period = std::chrono::nanoseconds(
            static_cast<std::int64_t>(1e9 / config.aravis_software_trigger_hz));
        for (auto next = std::chrono::steady_clock::now(); !stop_capture.load(); next += period) {
          std::this_thread::sleep_until(next);
          software_trigger->fireSoftwareTrigger();
        }
      });
    DaemonExit exit = DaemonExit::kStopped;
    while (!stop.load() && !timeUp(monotonicNowNs())) {
      if (std::optional<FrameSet> set = queue.pop(healthCheckNs())) {
        trackSet(*set);
        pool.release(*set);
      }
      notePairing(pairer.status());
      sets_dropped = queue.dropped();
      periodic(last_step, live_status);
      if (camerasLostTooLong()) {
        spdlog::error("every camera lost for {:.0f} ms (pipeline.devices_lost_exit_ms)", config.devices_lost_exit_ms);
        exit = DaemonExit::kDevicesLost;
        break;
      }
    }
    stop_capture = true;
    queue.close();
    for (std::thread& thread : threads) thread.join();
    while (std::optional<FrameSet> set = queue.pop(0)) pool.release(*set);
    pairer.flush();
    // The final status must account for every frame the cameras delivered: sets made since the
    // loop's last look and the frames the flush dropped.
    notePairing(pairer.status());
    return exit;
  }

  DaemonExit runBlobs(const std::atomic<bool>& stop, bool live_status) {
    RecordedBlobsLog log(spec.argument);
    replay_blobs.resize(static_cast<std::size_t>(rig.cameraCount()));
    while (!stop.load() && !timeUp(monotonicNowNs()) && log.next(blobs_message)) {
      fromBlobs(blobs_message, replay_blobs);
      const TrackStep& step = tracker->processBlobs(blobs_message.t_ns, replay_blobs);
      const TimeNs wall_offset = blobs_message.utime * 1000 - blobs_message.t_ns;
      track(blobs_message.t_ns, blobs_message.sequence, monotonicNowNs(), wall_offset, step);
      ++sets_tracked;
      last_step = &step;
      notifier.frameFlowed(monotonicNowNs());
      periodic(&step, live_status);
    }
    return DaemonExit::kStopped;
  }
};

Daemon::Daemon(DaemonConfig config, const SourceDecorator& decorate)
    : impl_(std::make_unique<Impl>(std::move(config), decorate)) {}
Daemon::~Daemon() = default;

void Daemon::watchMaskRequests(std::atomic<bool>& flag) { impl_->mask_request = &flag; }

DaemonStats Daemon::stats() const {
  const Impl& d = *impl_;
  DaemonStats stats;
  stats.sets_tracked = d.sets_tracked;
  stats.grab_events = d.grabs;
  stats.release_events = d.releases;
  const PublisherStats published = d.publisher->stats();
  stats.latency_p50_us = published.latency_p50_us;
  stats.latency_p99_us = published.latency_p99_us;
  stats.latency_samples = published.latency_samples;
  stats.messages_dropped = published.dropped;
  {
    std::lock_guard lock(d.processing_mutex);
    stats.processing_p50_us = d.processing_us.percentile(0.5);
    stats.processing_p99_us = d.processing_us.percentile(0.99);
  }
  stats.sets_dropped = d.sets_dropped;
  stats.frames_unpaired = d.frames_unpaired;
  stats.pool_exhausted = d.pool_exhausted;
  return stats;
}

std::string Daemon::describeSource() const {
  const Impl& d = *impl_;
  return d.config.source + " (" + std::to_string(d.rig.cameraCount()) + " cameras, " +
         (d.live() ? "live: a capture thread per camera" : "offline: one thread, the source's clock") + ")";
}

DaemonExit Daemon::run(const std::atomic<bool>& stop, bool live_status) {
  Impl& d = *impl_;
  if (d.source) {
    d.source->start();
    for (CameraIndex c = 0; c < d.source->cameraCount(); ++c) d.camera_names.push_back(d.source->camera(c).name());
  }
  d.started_ns = monotonicNowNs();
  // A live camera's silence counts from the start; offline, from the source's first frame.
  if (d.live()) d.clock_start_ns = d.started_ns;
  d.notifier.ready();
  DaemonExit exit = DaemonExit::kStopped;
  if (d.spec.kind == "blobs")
    exit = d.runBlobs(stop, live_status);
  else if (d.live())
    exit = d.runLive(stop, live_status);
  else
    exit = d.runOffline(stop, live_status);
  d.publishStatus(d.last_state);
  d.notifier.stopping();
  if (d.source) d.source->stop();
  d.publisher->flush();
  if (d.recorder) d.recorder->flush();
  if (live_status) std::printf("\n");
  return exit;
}

}  // namespace fingertrack
