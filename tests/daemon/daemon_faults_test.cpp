// Faults through the real daemon (issue 8, "Faults"), on a replay of the simulated chess scene
// read by the real ReplaySource; a SourceDecorator (the daemon's test seam) puts the test's
// streams in front of the cameras: one swallows camera 1's frames for a stretch, the way a
// stalled camera or cable looks to the capture code (grabs time out); one shows every camera's
// images a few frames late with a marker painted out, so that the filter rejects the
// measurements step after step. Everything is asserted on the times the messages carry (the
// daemon's clock offline is the replay's), so the tests do not depend on how fast this machine
// runs them.
#include <lcm/eventlog.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include <gtest/gtest.h>

#include "../support/temp_dir.hpp"
#include "fingertrack/daemon/daemon.hpp"
#include "fingertrack/publish/messages.hpp"
#include "fingertrack/sim/replay_writer.hpp"
#include "fingertrack/sim/simulator.hpp"

namespace fingertrack {
namespace {

namespace fs = std::filesystem;

/// Camera `stalled`'s frames with sequence in [from, to) never arrive: its grabs time out.
class StallingStream final : public CameraStream {
 public:
  StallingStream(CameraStream& inner, std::int64_t from, std::int64_t to) : inner_(inner), from_(from), to_(to) {}
  GrabStatus grab(CameraFrame& frame, TimeNs timeout_ns) noexcept override {
    const GrabStatus status = inner_.grab(frame, timeout_ns);
    if (status != GrabStatus::kFrame || frame.sequence < from_ || frame.sequence >= to_) return status;
    ++swallowed_;
    return GrabStatus::kTimeout;
  }
  CameraStats stats() const noexcept override {
    CameraStats stats = inner_.stats();
    stats.frames -= swallowed_;
    return stats;
  }
  std::string name() const override { return inner_.name(); }
  bool reconnect() noexcept override { return inner_.reconnect(); }

 private:
  CameraStream& inner_;
  std::int64_t from_, to_;
  std::int64_t swallowed_ = 0;
};

/// The inner source with some of its camera streams behind streams of the test's own.
class DecoratedSource final : public FrameSource {
 public:
  /// The stream to put in front of camera c's, or nullptr for camera c as it is.
  using Wrap = std::function<std::unique_ptr<CameraStream>(CameraStream& inner, CameraIndex c)>;
  DecoratedSource(std::unique_ptr<FrameSource> inner, const Wrap& wrap) : inner_(std::move(inner)) {
    for (CameraIndex c = 0; c < inner_->cameraCount(); ++c) streams_.push_back(wrap(inner_->camera(c), c));
  }
  int cameraCount() const override { return inner_->cameraCount(); }
  CameraStream& camera(CameraIndex index) override {
    const auto& own = streams_.at(static_cast<std::size_t>(index));
    return own ? *own : inner_->camera(index);
  }
  bool live() const override { return inner_->live(); }
  TimeNs wallOffsetNs() const override { return inner_->wallOffsetNs(); }
  void start() override { inner_->start(); }
  void stop() noexcept override { inner_->stop(); }

 private:
  std::unique_ptr<FrameSource> inner_;
  std::vector<std::unique_ptr<CameraStream>> streams_;
};

template <class Message>
std::vector<Message> readMessages(const fs::path& log_path, const std::string& channel) {
  std::vector<Message> messages;
  lcm_eventlog_t* log = lcm_eventlog_create(log_path.c_str(), "r");
  if (log == nullptr) ADD_FAILURE() << "cannot read " << log_path;
  while (log != nullptr) {
    lcm_eventlog_event_t* event = lcm_eventlog_read_next_event(log);
    if (event == nullptr) break;
    if (std::string(event->channel, static_cast<std::size_t>(event->channellen)) == channel) {
      Message message;
      if (message.decode(event->data, 0, static_cast<int>(event->datalen)) < 0) ADD_FAILURE() << "undecodable " << channel;
      messages.push_back(std::move(message));
    }
    lcm_eventlog_free_event(event);
  }
  if (log) lcm_eventlog_destroy(log);
  return messages;
}

bool allFinite(const pose_t& p) {
  bool finite = std::isfinite(p.alpha) && std::isfinite(p.beta) && std::isfinite(p.grab_strength);
  auto check = [&](const auto& values) {
    for (double v : values) finite = finite && std::isfinite(v);
  };
  check(p.tip_position), check(p.tip_orientation), check(p.base_position), check(p.base_orientation);
  check(p.velocity), check(p.angular_velocity);
  for (int i = 0; i < 4; ++i) check(p.markers[i]);
  for (int i = 0; i < 3; ++i) check(p.tip_position_covariance[i]), check(p.orientation_covariance[i]);
  return finite;
}

sim::ScenarioSpec chessSpec(int frames) {
  sim::ScenarioSpec spec = sim::scenarioByName("chess");
  spec.frames = frames;
  return spec;
}

/// The simulated chess scene as a replay, run through the real daemon (the real ReplaySource)
/// with its cameras behind the test's streams; the messages go to `out`.
struct ChessReplay {
  ChessReplay(const std::string& name, int frames)
      : dir(test::freshDir(name)), spec(chessSpec(frames)), simulator(sim::makeRig(), GloveModel{}, spec),
        out(dir / "out.lcmlog") {
    sim::writeReplay((dir / "replay").string(), simulator, 0, spec.frames);
    config.source = "replay:" + (dir / "replay").string();
    config.lcm_url = "file://" + out.string() + "?mode=w";
  }
  DaemonExit run(const DecoratedSource::Wrap& wrap) {
    Daemon daemon(config, [&](std::unique_ptr<FrameSource> inner) -> std::unique_ptr<FrameSource> {
      return std::make_unique<DecoratedSource>(std::move(inner), wrap);
    });
    const std::atomic<bool> stop{false};
    return daemon.run(stop, false);
  }

  fs::path dir;
  sim::ScenarioSpec spec;
  sim::Simulator simulator;
  fs::path out;
  DaemonConfig config;
};

constexpr int kFrames = 110;
constexpr std::int64_t kStallFrom = 30;  // camera 1's last frame before the stall is 29
constexpr std::int64_t kStallTo = 75;    // its first frame after it (0.4 s later at 120 fps)

TEST(DaemonFaults, OneCameraStallsIsNamedPosesCoastToLostAndTrackingResumes) {
  ChessReplay replay("ft_daemon_stall", kFrames);
  ASSERT_EQ(replay.run([](CameraStream& camera, CameraIndex c) -> std::unique_ptr<CameraStream> {
              if (c != 1) return nullptr;
              return std::make_unique<StallingStream>(camera, kStallFrom, kStallTo);
            }),
            DaemonExit::kStopped);
  const fs::path& out = replay.out;
  const sim::Simulator& simulator = replay.simulator;
  const sim::ScenarioSpec& spec = replay.spec;
  const DaemonConfig& config = replay.config;
  const auto poses = readMessages<pose_t>(out, kPoseChannel);
  const auto predicted = readMessages<pose_t>(out, kPredictedPoseChannel);
  const auto statuses = readMessages<status_t>(out, kStatusChannel);
  ASSERT_FALSE(poses.empty());
  ASSERT_FALSE(statuses.empty());

  // Filter health: nothing non-finite, in any pose, after the fault or before.
  for (std::size_t i = 0; i < poses.size(); ++i) EXPECT_TRUE(allFinite(poses[i])) << "pose " << i;
  for (std::size_t i = 0; i < predicted.size(); ++i) EXPECT_TRUE(allFinite(predicted[i])) << "predicted " << i;

  const std::int64_t last_frame_us = simulator.frameTime(kStallFrom - 1) / 1000;
  const std::int64_t back_us = simulator.frameTime(kStallTo) / 1000;

  // The stall is named, by a status sent for it, within 100 ms of camera 1's last frame.
  std::optional<std::size_t> stalled;
  for (std::size_t i = 0; i < statuses.size() && !stalled; ++i) {
    ASSERT_EQ(statuses[i].camera_count, 2);
    if (statuses[i].camera_state[1] == status_t::CAMERA_STALLED) stalled = i;
  }
  ASSERT_TRUE(stalled) << "no status names camera 1 stalled";
  const status_t& notice = statuses[*stalled];
  const double notice_ms = 1e-3 * static_cast<double>(notice.utime - last_frame_us);
  std::printf("stall notice %.2f ms after camera 1's last frame (age reported %.2f ms)\n", notice_ms,
              notice.last_frame_age_ms[1]);
  EXPECT_GT(notice.utime, last_frame_us);
  EXPECT_LE(notice_ms, 100.0);
  // Not before the configured threshold, and the age it reports is the one the times say.
  EXPECT_GT(notice.last_frame_age_ms[1], config.stall_min_ms);
  EXPECT_NEAR(notice.last_frame_age_ms[1], notice_ms, 0.01);
  EXPECT_EQ(notice.camera_state[0], status_t::CAMERA_STREAMING);
  EXPECT_LT(notice.utime, back_us);
  // ... and when the frames return, a status says so before the run ends.
  bool streams_again = false;
  for (std::size_t i = *stalled + 1; i < statuses.size(); ++i)
    streams_again = streams_again || (statuses[i].camera_state[1] == status_t::CAMERA_STREAMING &&
                                      statuses[i].utime >= back_us && statuses[i].utime < back_us + 100'000);
  EXPECT_TRUE(streams_again);

  // Tracking before the stall. During it the filter steps blind on camera 0's frames from the
  // notice on: predicting, until one lost pose announces the loss, then nothing until the
  // frames return.
  bool tracking_before = false;
  std::vector<const pose_t*> in_stall;
  std::optional<std::size_t> first_back;
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const pose_t& p = poses[i];
    if (p.utime <= last_frame_us)
      tracking_before = tracking_before || p.tracking_state == pose_t::TRACKING;
    else if (p.utime < back_us)
      in_stall.push_back(&p);
    else if (!first_back)
      first_back = i;
  }
  EXPECT_TRUE(tracking_before);
  ASSERT_GE(in_stall.size(), 2u);
  std::int64_t frame = 0;
  while (simulator.frameTime(static_cast<int>(frame)) / 1000 < notice.utime) ++frame;
  for (std::size_t i = 0; i < in_stall.size(); ++i, ++frame) {
    SCOPED_TRACE("pose " + std::to_string(i) + " of the stall");
    EXPECT_EQ(in_stall[i]->utime, simulator.frameTime(static_cast<int>(frame)) / 1000);
    EXPECT_EQ(in_stall[i]->sequence, frame) << "camera 0's frame";
    EXPECT_EQ(in_stall[i]->tracking_state, i + 1 < in_stall.size() ? pose_t::PREDICTING : pose_t::LOST);
  }
  // Lost once lost_after_s (0.1 s) passed without a measurement, at the next frame.
  const double lost_ms = 1e-3 * static_cast<double>(in_stall.back()->utime - last_frame_us);
  std::printf("lost %.2f ms after camera 1's last frame\n", lost_ms);
  EXPECT_GT(lost_ms, 100.0);
  EXPECT_LE(lost_ms, 100.0 + 1e3 / spec.fps + 0.01);

  // Tracking again within 3 frames of the first complete pair.
  ASSERT_TRUE(first_back);
  EXPECT_EQ(poses[*first_back].utime, back_us);
  std::optional<int> resumed_after;
  for (int k = 0; k < 3 && *first_back + static_cast<std::size_t>(k) < poses.size() && !resumed_after; ++k)
    if (poses[*first_back + static_cast<std::size_t>(k)].tracking_state == pose_t::TRACKING) resumed_after = k + 1;
  ASSERT_TRUE(resumed_after) << "not tracking within 3 frames of camera 1's return";
  std::printf("tracking again at frame %d of the first complete pairs\n", *resumed_after);

  // The final status accounts for the fault: camera 1 missed the window, the filter was reset by
  // the silence, and both cameras stream.
  const status_t& last = statuses.back();
  EXPECT_EQ(last.frames_received[0], kFrames);
  EXPECT_EQ(last.frames_received[1], kFrames - (kStallTo - kStallFrom));
  EXPECT_EQ(last.camera_state[0], status_t::CAMERA_STREAMING);
  EXPECT_EQ(last.camera_state[1], status_t::CAMERA_STREAMING);
  EXPECT_GE(last.filter_resets_timeout, 1);
  EXPECT_EQ(last.filter_resets_numerical, 0);
}

// Every camera shows, for its frames with sequence in [from, to), the image of its frame `delay`
// frames earlier with the tip marker painted out: the glove lags behind the filter's prediction
// by the distance it moved in `delay` frames, inside the matcher's prior gate (15 mm) but far
// outside the filter's gates, and three markers are seen. The images are real renders, so the
// three markers are found; only the filter finds them where they should not be. Three markers,
// not a chain: the tracker restarts the filter from a full chain that it rejects, not from a
// partial one, so the filter rejects step after step.
class LaggingStream final : public CameraStream {
 public:
  LaggingStream(CameraStream& inner, CameraIndex camera, const sim::Simulator& simulator, std::int64_t delay,
                std::int64_t from, std::int64_t to)
      : inner_(inner), camera_(static_cast<std::size_t>(camera)), simulator_(simulator), delay_(delay), from_(from),
        to_(to), past_(static_cast<std::size_t>(delay)) {}
  GrabStatus grab(CameraFrame& frame, TimeNs timeout_ns) noexcept override {
    const GrabStatus status = inner_.grab(frame, timeout_ns);
    if (status != GrabStatus::kFrame) return status;
    // past_[sequence mod delay] holds the image `delay` frames before this one.
    Image& slot = past_[static_cast<std::size_t>(frame.sequence % delay_)];
    if (frame.sequence >= from_ && frame.sequence < to_) {
      const sim::FrameTruth truth = simulator_.truth(static_cast<int>(frame.sequence - delay_));
      paintOut(slot, truth.projected_px[camera_][kMarkerCount - 1], truth.radius_px[camera_][kMarkerCount - 1] + 4.0);
      std::swap(slot, frame.image);
    } else {
      slot = frame.image;
    }
    return status;
  }
  CameraStats stats() const noexcept override { return inner_.stats(); }
  std::string name() const override { return inner_.name(); }
  bool reconnect() noexcept override { return inner_.reconnect(); }

 private:
  static void paintOut(Image& image, const Vec2& centre_px, double radius_px) {
    for (int y = 0; y < image.height_px; ++y)
      for (int x = 0; x < image.width_px; ++x)
        if ((Vec2(x, y) - centre_px).norm() <= radius_px) image.row(y)[x] = 0;
  }
  CameraStream& inner_;
  std::size_t camera_;
  const sim::Simulator& simulator_;
  std::int64_t delay_, from_, to_;
  std::vector<Image> past_;
};

// The chess glove rests for the first ~0.55 s, then moves 2-3 mm per frame at 120 fps: 6 frames
// behind is 13-16 mm behind at frames 108-114.
constexpr int kLagFrames = 140;
constexpr std::int64_t kLagDelay = 6;
constexpr std::int64_t kLagFrom = 100;
constexpr std::int64_t kLagTo = 115;

// Issue 8, "Filter health": consecutive rejected updates reset the filter, and
// FINGERTRACK_STATUS counts the resets.
TEST(DaemonFaults, ConsecutiveRejectedUpdatesResetTheFilterAndTheStatusCountsThem) {
  ChessReplay replay("ft_daemon_lag", kLagFrames);
  // The matcher's prior gate widened from 15 to 30 mm, so that the lagging markers are found
  // whatever the glove's speed: with 15 mm only a lag of 4 frames falls between the two gates.
  replay.config.tracker.reconstruction.matcher.prior_gate = 0.03;
  const sim::Simulator& simulator = replay.simulator;
  ASSERT_EQ(replay.run([&](CameraStream& camera, CameraIndex c) -> std::unique_ptr<CameraStream> {
              return std::make_unique<LaggingStream>(camera, c, simulator, kLagDelay, kLagFrom, kLagTo);
            }),
            DaemonExit::kStopped);
  const fs::path& out = replay.out;
  const DaemonConfig& config = replay.config;
  const auto poses = readMessages<pose_t>(out, kPoseChannel);
  const auto statuses = readMessages<status_t>(out, kStatusChannel);
  ASSERT_FALSE(poses.empty());
  ASSERT_FALSE(statuses.empty());
  for (std::size_t i = 0; i < poses.size(); ++i) EXPECT_TRUE(allFinite(poses[i])) << "pose " << i;
  // Tracking up to the lag; predicting while the steps are rejected; lost at the
  // max_consecutive_rejected_steps'th (the reset), and lost while only three markers are seen
  // (a lost filter starts from a full chain only); tracking at the first full chain again.
  const int max_rejected = config.tracker.filter.max_consecutive_rejected_steps;
  int in_lag = 0;
  for (const pose_t& p : poses) {
    SCOPED_TRACE("frame " + std::to_string(p.sequence));
    if (p.sequence == kLagFrom - 1 || p.sequence == kLagTo) {
      EXPECT_EQ(p.tracking_state, pose_t::TRACKING);
    }
    if (p.sequence < kLagFrom || p.sequence >= kLagTo) continue;
    ++in_lag;
    EXPECT_EQ(p.tracking_state, p.sequence < kLagFrom + max_rejected - 1 ? pose_t::PREDICTING : pose_t::LOST);
  }
  EXPECT_EQ(in_lag, kLagTo - kLagFrom) << "a pose per frame set";

  const status_t& last = statuses.back();
  std::printf("filter resets: %lld after rejections, %lld timeout, %lld numerical\n",
              static_cast<long long>(last.filter_resets_rejections), static_cast<long long>(last.filter_resets_timeout),
              static_cast<long long>(last.filter_resets_numerical));
  EXPECT_EQ(last.filter_resets_rejections, 1);
  EXPECT_EQ(last.filter_resets_timeout, 0) << "the rejections reset it before lost_after_s";
  EXPECT_EQ(last.filter_resets_numerical, 0);
  EXPECT_EQ(last.frames_received[0], kLagFrames);
}

}  // namespace
}  // namespace fingertrack
