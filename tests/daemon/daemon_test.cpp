// fingertrackd's pipeline against the in-process tracker and the simulator's truth: what it
// writes must be exactly what the library computes, a recorded run must replay to the same
// messages, and bad configuration must be refused before anything runs.
#include <lcm/eventlog.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <thread>
#include <sstream>

#include <gtest/gtest.h>

#include "../support/temp_dir.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/daemon/daemon.hpp"
#include "fingertrack/publish/messages.hpp"
#include "fingertrack/sim/replay_writer.hpp"
#include "fingertrack/sim/simulator.hpp"
#include "fingertrack/sources/replay_source.hpp"

namespace fingertrack {
namespace {

namespace fs = std::filesystem;

using test::freshDir;

/// Encoded messages of one channel of an LCM log, in log order.
std::vector<std::vector<std::uint8_t>> readChannel(const fs::path& log_path, const std::string& channel) {
  std::vector<std::vector<std::uint8_t>> messages;
  lcm_eventlog_t* log = lcm_eventlog_create(log_path.c_str(), "r");
  if (log == nullptr) ADD_FAILURE() << "cannot read " << log_path;
  while (log != nullptr) {
    lcm_eventlog_event_t* event = lcm_eventlog_read_next_event(log);
    if (event == nullptr) break;
    if (std::string(event->channel, static_cast<std::size_t>(event->channellen)) == channel) {
      const auto* data = static_cast<const std::uint8_t*>(event->data);
      messages.emplace_back(data, data + event->datalen);
    }
    lcm_eventlog_free_event(event);
  }
  if (log) lcm_eventlog_destroy(log);
  return messages;
}

template <class Message>
std::vector<std::uint8_t> encoded(const Message& message) {
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(message.getEncodedSize()));
  message.encode(bytes.data(), 0, static_cast<int>(bytes.size()));
  return bytes;
}

struct Replay {
  fs::path dir;
  sim::ScenarioSpec spec;
};

const Replay& chessReplay() {
  static const Replay replay = [] {
    Replay r{freshDir("ft_daemon_replay"), sim::scenarioByName("chess")};
    r.spec.frames = 150;
    sim::Simulator simulator(sim::makeRig(), GloveModel{}, r.spec);
    sim::writeReplay(r.dir.string(), simulator, 0, r.spec.frames);
    return r;
  }();
  return replay;
}

DaemonConfig offlineConfig(const fs::path& out_log) {
  DaemonConfig config;
  config.source = "replay:" + chessReplay().dir.string();
  config.lcm_url = "file://" + out_log.string() + "?mode=w";
  return config;
}

void runDaemon(const DaemonConfig& config) {
  Daemon daemon(config);
  const std::atomic<bool> stop{false};
  EXPECT_EQ(daemon.run(stop, false), DaemonExit::kStopped);
}

TEST(Daemon, ReplayPublishesExactlyTheInProcessPosesCloseToTheTruth) {
  const Replay& replay = chessReplay();
  const fs::path out = freshDir("ft_daemon_out") / "poses.lcmlog";
  runDaemon(offlineConfig(out));
  const auto published = readChannel(out, kPoseChannel);
  const auto predicted = readChannel(out, kPredictedPoseChannel);
  ASSERT_EQ(published.size(), static_cast<std::size_t>(replay.spec.frames));
  ASSERT_EQ(predicted.size(), published.size());

  const GloveModel glove = loadGlove((replay.dir / "glove.yaml").string());
  Tracker tracker(loadStereoCalibration((replay.dir / "calibration.yaml").string()), glove);
  ReplaySource source(replay.dir.string());
  source.start();
  sim::Simulator simulator(sim::makeRig(), glove, replay.spec);
  CameraFrame frames[2];
  pose_t pose{}, pose_ahead{};
  double error_sq = 0.0;
  int tracked = 0;
  for (int i = 0; i < replay.spec.frames; ++i) {
    ASSERT_EQ(source.camera(0).grab(frames[0], 0), GrabStatus::kFrame);
    ASSERT_EQ(source.camera(1).grab(frames[1], 0), GrabStatus::kFrame);
    const ImageView views[2] = {frames[0].image.view(), frames[1].image.view()};
    const TrackStep& step = tracker.process(frames[0].t_ns, views);
    const FrameMetadata frame{frames[0].t_ns, 0, frames[0].sequence};
    toPose(step, frame, glove, pose);
    toPredictedPose(step, frame, glove, pose_ahead);
    ASSERT_EQ(published[static_cast<std::size_t>(i)], encoded(pose)) << "pose " << i;
    ASSERT_EQ(predicted[static_cast<std::size_t>(i)], encoded(pose_ahead)) << "predicted " << i;
    EXPECT_EQ(pose.sequence, i);
    EXPECT_EQ(pose.utime, simulator.frameTime(i) / 1000);
    if (pose.tracking_state != pose_t::TRACKING) continue;
    const Vec3 tip(pose.tip_position[0], pose.tip_position[1], pose.tip_position[2]);
    error_sq += (tip - simulator.truth(i).T_world_tip.translation()).squaredNorm();
    ++tracked;
  }
  EXPECT_GT(tracked, replay.spec.frames * 9 / 10);
  // The benchmark's chess tip RMSE is below 0.1 mm; a short run starts from the first chain.
  EXPECT_LT(std::sqrt(error_sq / tracked), 0.0005);
}

TEST(Daemon, RecordedBlobsReplayToTheSameMessagesBitForBit) {
  const fs::path dir = freshDir("ft_daemon_record");
  DaemonConfig live = offlineConfig(dir / "live.lcmlog");
  live.record_file = (dir / "record.lcmlog").string();
  live.debug_image_rate_hz = 60.0;
  runDaemon(live);
  const auto debug_images = readChannel(dir / "live.lcmlog", kDebugImageChannel);
  ASSERT_GE(debug_images.size(), 2u);
  debug_image_t image;
  ASSERT_GT(image.decode(debug_images.front().data(), 0, static_cast<int>(debug_images.front().size())), 0);
  EXPECT_EQ(image.width, 1280 / live.debug_image_downsample);
  EXPECT_EQ(image.height, 1024 / live.debug_image_downsample);

  DaemonConfig again;
  again.source = "blobs:" + live.record_file;
  again.calibration_file = (chessReplay().dir / "calibration.yaml").string();
  again.glove_file = (chessReplay().dir / "glove.yaml").string();
  again.lcm_url = "file://" + (dir / "again.lcmlog").string() + "?mode=w";
  runDaemon(again);

  for (const char* channel : {kPoseChannel, kPredictedPoseChannel, kGrabChannel}) {
    const auto first = readChannel(dir / "live.lcmlog", channel);
    const auto recorded = readChannel(dir / "record.lcmlog", channel);
    const auto replayed = readChannel(dir / "again.lcmlog", channel);
    EXPECT_EQ(first, recorded) << channel;
    EXPECT_EQ(first, replayed) << channel;
  }
  EXPECT_EQ(readChannel(dir / "live.lcmlog", kPoseChannel).size(), 150u);
  EXPECT_EQ(readChannel(dir / "record.lcmlog", kBlobsChannel).size(), 150u);
}

TEST(DaemonConfig, ShippedFileIsTheDocumentedDefaults) {
  const DaemonConfig shipped = loadDaemonConfig(FT_SOURCE_DIR "/config/fingertrackd.yaml");
  std::ifstream in(FT_SOURCE_DIR "/config/fingertrackd.yaml");
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str(), effectiveConfigYaml(DaemonConfig{}));
  EXPECT_EQ(effectiveConfigYaml(shipped), effectiveConfigYaml(DaemonConfig{}));
}

TEST(DaemonConfig, BadKeysAndValuesAreRefusedNamingFileKeyValueAndRule) {
  const fs::path dir = freshDir("ft_daemon_config");
  const std::map<std::string, std::pair<std::string, std::string>> cases = {
      {"lcm:\n  urll: x\n", {"lcm.urll", "is not a known key"}},
      {"lcm:\n  status_rate_hz: 0.5\n", {"lcm.status_rate_hz", "must be in [1, 1000]"}},
      {"source:\n  spec: \"webcam\"\n", {"source.spec", "must be sim"}},
      {"tracker:\n  grab:\n    release_threshold_deg: 70\n",
       {"tracker.grab.release_threshold_deg", "must be < grab_threshold_deg"}},
      {"source:\n  sim:\n    max_frames: 1.5\n", {"source.sim.max_frames", "whole number"}},
      {"pipeline:\n  reconnect_initial_ms: 0\n", {"pipeline.reconnect_initial_ms", "must be in [1, 60000]"}},
      {"pipeline:\n  reconnect_initial_ms: 500\n  reconnect_max_ms: 200\n",
       {"pipeline.reconnect_max_ms", "must be ≥ pipeline.reconnect_initial_ms (500)"}},
      {"pipeline:\n  devices_lost_exit_ms: -1\n", {"pipeline.devices_lost_exit_ms", "must be in [0, "}},
  };
  for (const auto& [body, expected] : cases) {
    const fs::path file = dir / "bad.yaml";
    std::ofstream(file) << "%YAML:1.0\n---\n" << body;
    try {
      loadDaemonConfig(file.string());
      ADD_FAILURE() << "accepted:\n" << body;
    } catch (const InputError& error) {
      EXPECT_EQ(error.file(), file.string());
      EXPECT_EQ(error.key(), expected.first) << body;
      EXPECT_NE(error.rule().find(expected.second), std::string::npos) << error.what();
    }
  }
}

TEST(Daemon, RefusesABadCalibrationBeforeRunning) {
  const fs::path dir = freshDir("ft_daemon_badcal");
  DaemonConfig config = offlineConfig(dir / "never.lcmlog");
  config.calibration_file = (dir / "missing.yaml").string();
  EXPECT_THROW(Daemon{config}, InputError);
  EXPECT_FALSE(fs::exists(dir / "never.lcmlog"));
  config = offlineConfig(dir / "never.lcmlog");
  config.source = "blobs:" + (dir / "x.lcmlog").string();
  try {
    Daemon daemon(config);
    FAIL() << "blobs: without a calibration was accepted";
  } catch (const InputError& error) {
    EXPECT_EQ(error.key(), "rig.calibration_file");
  }
}

/// A datagram socket standing in for systemd's notify socket, read continuously as systemd
/// does (a unix datagram queue holds only a few messages; a full one blocks the sender).
class NotifySocket {
 public:
  explicit NotifySocket(const fs::path& path) : path_(path) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    std::snprintf(address.sun_path, sizeof address.sun_path, "%s", path.c_str());
    fs::remove(path);
    if (::bind(fd_, reinterpret_cast<const sockaddr*>(&address), sizeof address) != 0)
      ADD_FAILURE() << "cannot bind " << path;
    timeval timeout{0, 50'000};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
    reader_ = std::thread([this] {
      char buffer[4096];
      while (!stop_.load()) {
        const ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
        if (n <= 0) continue;
        std::lock_guard lock(mutex_);
        messages_.emplace_back(buffer, static_cast<std::size_t>(n));
      }
    });
  }
  ~NotifySocket() {
    stop_ = true;
    reader_.join();
    ::close(fd_);
    fs::remove(path_);
  }
  /// Everything received so far, after the sender's last message had time to arrive.
  std::vector<std::string> received() const {
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    std::lock_guard lock(mutex_);
    return messages_;
  }

 private:
  fs::path path_;
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  mutable std::mutex mutex_;
  std::vector<std::string> messages_;
  std::thread reader_;
};

int count(const std::vector<std::string>& messages, const std::string& prefix) {
  int n = 0;
  for (const std::string& m : messages) n += m.rfind(prefix, 0) == 0 ? 1 : 0;
  return n;
}

TEST(Daemon, TellsSystemdReadyStatusAndFeedsTheWatchdogWhileFramesFlow) {
  const fs::path dir = freshDir("ft_daemon_notify");
  const NotifySocket socket(dir / "notify");
  ::setenv("NOTIFY_SOCKET", (dir / "notify").c_str(), 1);
  // WatchdogSec = 20 ms: fed every 10 ms of frames.
  ::setenv("WATCHDOG_USEC", "20000", 1);
  ::setenv("WATCHDOG_PID", std::to_string(::getpid()).c_str(), 1);
  DaemonConfig config;
  config.source = "sim";
  config.sim.scenario = "static";
  config.sim.max_frames = 60;
  config.sim.rate = 1.0;  // 0.5 s of real time
  config.lcm_url = "file://" + (dir / "out.lcmlog").string() + "?mode=w";
  runDaemon(config);
  ::unsetenv("NOTIFY_SOCKET");
  ::unsetenv("WATCHDOG_USEC");
  ::unsetenv("WATCHDOG_PID");
  const std::vector<std::string> messages = socket.received();
  EXPECT_EQ(count(messages, "READY=1"), 1);
  EXPECT_GE(count(messages, "STATUS="), 1);
  EXPECT_EQ(count(messages, "STOPPING=1"), 1);
  // 0.5 s of frames at one feed per 10 ms; the loaded test machine may stretch the run.
  EXPECT_GE(count(messages, "WATCHDOG=1"), 20);
  EXPECT_LE(count(messages, "WATCHDOG=1"), 60);
  EXPECT_EQ(messages.front(), "READY=1");
  EXPECT_EQ(messages.back(), "STOPPING=1");
}

}  // namespace
}  // namespace fingertrack
