// The real fingertrackd against live sources, end to end: two arv-fake-gv-camera-0.8 processes
// (GigE Vision over loopback) and the V4L2 device model served to the daemon by the LD_PRELOAD
// shim. What the daemon wrote (--lcm-url file://…) is decoded with the generated types and
// checked against what the cameras did. ctest runs this binary under tests/publish/netns_run.sh,
// so every test has a private network namespace; 127.0.0.2 is added to its lo here.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <lcm/eventlog.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "fingertrack/aravis/aravis_source.hpp"
#include "fingertrack/camera/rig.hpp"
#include "fingertrack/pose_t.hpp"
#include "fingertrack/publish/messages.hpp"
#include "fingertrack/sim/sim_rig.hpp"
#include "fingertrack/status_t.hpp"

namespace fingertrack {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

fs::path freshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() /
                       (name + "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name() +
                        "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string readText(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

/// A child process with its output in a file; killed by the kernel if the test dies.
class Child {
 public:
  Child(const std::vector<std::string>& argv, const fs::path& output,
        const std::map<std::string, std::string>& env = {}) {
    pid_ = fork();
    if (pid_ != 0) return;
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    const int fd = open(output.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, STDOUT_FILENO);
    dup2(fd, STDERR_FILENO);
    for (const auto& [name, value] : env) setenv(name.c_str(), value.c_str(), 1);
    std::vector<char*> args;
    for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execvp(args[0], args.data());
    std::fprintf(stderr, "cannot run %s: %s\n", args[0], std::strerror(errno));
    std::_Exit(127);
  }
  ~Child() { kill(SIGKILL); }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  pid_t pid() const { return pid_; }
  bool running() {
    if (pid_ <= 0) return false;
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) != pid_) return true;
    finish(status);
    return false;
  }
  void kill(int signal) {
    if (!running()) return;
    ::kill(pid_, signal);
    if (signal == SIGKILL) {
      int status = 0;
      waitpid(pid_, &status, 0);
      finish(status);
    }
  }
  /// The exit code, or -1 when it did not exit within `timeout` (it is killed then), or
  /// 128 + signal when a signal ended it.
  int waitExit(std::chrono::seconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (running() && Clock::now() < deadline) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (running()) {
      kill(SIGKILL);
      return -1;
    }
    return exit_code_;
  }

 private:
  void finish(int status) {
    exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    pid_ = 0;
  }
  pid_t pid_ = 0;
  int exit_code_ = -1;
};

/// Waits (the daemon's own pace, not a measurement) until `file` contains `text`.
bool waitForText(const fs::path& file, const std::string& text, std::chrono::seconds timeout,
                 std::chrono::milliseconds poll = std::chrono::milliseconds(50)) {
  const auto deadline = Clock::now() + timeout;
  while (Clock::now() < deadline) {
    if (readText(file).find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(poll);
  }
  return false;
}

/// What a process holds: open descriptors and resident memory.
struct ProcessFootprint {
  int fds = 0;
  long rss_kib = 0;
};

ProcessFootprint footprint(pid_t pid) {
  ProcessFootprint out;
  const fs::path proc = "/proc/" + std::to_string(pid);
  std::error_code error;
  for (auto it = fs::directory_iterator(proc / "fd", error); !error && it != fs::directory_iterator(); it.increment(error))
    ++out.fds;
  std::istringstream status(readText(proc / "status"));
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmRSS:", 0) == 0) out.rss_kib = std::strtol(line.c_str() + 6, nullptr, 10);
  return out;
}

/// How the daemon's log line ends when a camera came back for the `count`th time.
std::string reconnectLine(int count) { return "(reconnect " + std::to_string(count) + ")"; }

/// Per camera `c`: the statuses where it went LOST (from another state), and whether each such
/// episode ended in STREAMING before the next one.
struct LossEpisodes {
  int losses = 0;
  int recovered = 0;
  int pairs_resumed = 0;
};

LossEpisodes lossEpisodes(const std::vector<status_t>& statuses, int c) {
  LossEpisodes out;
  bool lost = false;
  std::int64_t pairs_at_recovery = -1;
  for (const status_t& s : statuses) {
    const bool now_lost = s.camera_state[c] == status_t::CAMERA_LOST;
    if (now_lost && !lost) ++out.losses;
    if (lost && s.camera_state[c] == status_t::CAMERA_STREAMING) {
      ++out.recovered;
      lost = false;
      pairs_at_recovery = s.pairs_made;
      continue;
    }
    if (!lost && pairs_at_recovery >= 0 && s.pairs_made > pairs_at_recovery) {
      ++out.pairs_resumed;
      pairs_at_recovery = -1;
    }
    if (now_lost) {
      lost = true;
      pairs_at_recovery = -1;
    }
  }
  return out;
}

struct Output {
  std::vector<status_t> statuses;
  std::vector<pose_t> poses;
};

Output readOutput(const fs::path& log_path) {
  Output out;
  lcm_eventlog_t* log = lcm_eventlog_create(log_path.c_str(), "r");
  if (log == nullptr) {
    ADD_FAILURE() << "cannot read the daemon's LCM log " << log_path;
    return out;
  }
  while (lcm_eventlog_event_t* event = lcm_eventlog_read_next_event(log)) {
    const std::string channel(event->channel, static_cast<std::size_t>(event->channellen));
    const int length = static_cast<int>(event->datalen);
    if (channel == kStatusChannel) {
      status_t status;
      EXPECT_EQ(status.decode(event->data, 0, length), length);
      out.statuses.push_back(status);
    } else if (channel == kPoseChannel) {
      pose_t pose;
      EXPECT_EQ(pose.decode(event->data, 0, length), length);
      out.poses.push_back(pose);
    }
    lcm_eventlog_free_event(event);
  }
  lcm_eventlog_destroy(log);
  if (std::getenv("FT_E2E_PRINT_STATUS") != nullptr)
    for (const status_t& s : out.statuses)
      std::printf("status %6.2f s: frames %lld %lld pairs %lld unpaired %lld skew %lld us\n", s.uptime_s,
                  static_cast<long long>(s.frames_received[0]), static_cast<long long>(s.frames_received[1]),
                  static_cast<long long>(s.pairs_made), static_cast<long long>(s.pairs_unpaired),
                  static_cast<long long>(s.skew_us));
  return out;
}

/// A 2-camera calibration for images of the given size (the simulated rig's geometry).
fs::path writeCalibration(const fs::path& dir, int width_px, int height_px) {
  sim::SimRigOptions options;
  options.width_px = width_px;
  options.height_px = height_px;
  const fs::path path = dir / "calibration.yaml";
  saveStereoCalibration(path.string(), sim::makeRig(options));
  return path;
}

fs::path writeConfig(const fs::path& dir, const std::string& body) {
  const fs::path path = dir / "fingertrackd.yaml";
  std::ofstream(path) << "%YAML:1.0\n---\n" << body;
  return path;
}

std::vector<std::string> daemonCommand(const std::string& source, const fs::path& calibration,
                                       const fs::path& config, const fs::path& lcm_log,
                                       double seconds) {
  return {FINGERTRACKD, "--source", source, "--calibration", calibration.string(),
          "--config", config.string(), "--lcm-url", "file://" + lcm_log.string() + "?mode=w",
          "--seconds", std::to_string(seconds), "--quiet"};
}

/// Frames per second of camera c between the first status after `settle_s` and the last one.
double frameRateHz(const std::vector<status_t>& statuses, int c, double settle_s) {
  const auto first = std::find_if(statuses.begin(), statuses.end(),
                                  [&](const status_t& s) { return s.uptime_s >= settle_s; });
  if (first == statuses.end() || first->uptime_s >= statuses.back().uptime_s) return 0.0;
  const auto frames = static_cast<double>(statuses.back().frames_received[c] - first->frames_received[c]);
  return frames / (statuses.back().uptime_s - first->uptime_s);
}

/// What holds for every run of the daemon: no NaN in any pose, no glove in the test images,
/// one pose per tracked pair with camera 0's frame numbers in order, pairs no more than the
/// frames of either camera.
void expectConsistentRun(const Output& out) {
  ASSERT_FALSE(out.statuses.empty());
  const status_t& last = out.statuses.back();
  ASSERT_EQ(last.camera_count, 2);
  for (const pose_t& pose : out.poses) {
    EXPECT_EQ(pose.tracking_state, pose_t::LOST);
    for (double v : pose.tip_position) EXPECT_TRUE(std::isfinite(v));
    for (double v : pose.tip_orientation) EXPECT_TRUE(std::isfinite(v));
    for (const auto& row : pose.tip_position_covariance)
      for (double v : row) EXPECT_TRUE(std::isfinite(v));
  }
  for (std::size_t i = 1; i < out.poses.size(); ++i)
    EXPECT_GT(out.poses[i].sequence, out.poses[i - 1].sequence) << "pose " << i;
  for (std::size_t i = 1; i < out.statuses.size(); ++i) {
    EXPECT_GE(out.statuses[i].pairs_made, out.statuses[i - 1].pairs_made);
    for (int c = 0; c < 2; ++c)
      EXPECT_GE(out.statuses[i].frames_received[c], out.statuses[i - 1].frames_received[c]);
  }
  // Every frame a camera delivered went into a set or was counted unpaired.
  EXPECT_EQ(last.frames_received[0] + last.frames_received[1], 2 * last.pairs_made + last.pairs_unpaired);
  // The last status counts the sets paired before tracking stopped; up to a queue's worth of
  // them were still waiting and were not tracked.
  EXPECT_LE(static_cast<std::int64_t>(out.poses.size()), last.pairs_made);
  EXPECT_GE(static_cast<std::int64_t>(out.poses.size()), last.pairs_made - 4);
  EXPECT_EQ(last.messages_dropped, 0);
}

/// A 2-camera run in which camera `lost` went away and came back `cycles` times: every loss was
/// reported and ended with the camera streaming and pairs forming again, the reconnects are
/// counted, and the other camera was never lost and kept its rate (within `rate_tolerance`).
void expectReconnectedRun(const Output& out, int lost, int cycles, double rate_hz, double rate_tolerance) {
  expectConsistentRun(out);
  if (out.statuses.empty()) return;
  const status_t& last = out.statuses.back();
  const int other = 1 - lost;
  const LossEpisodes episodes = lossEpisodes(out.statuses, lost);
  EXPECT_EQ(episodes.losses, cycles);
  EXPECT_EQ(episodes.recovered, cycles);
  EXPECT_EQ(episodes.pairs_resumed, cycles);
  EXPECT_EQ(last.camera_reconnects[lost], cycles);
  EXPECT_EQ(last.camera_reconnects[other], 0);
  EXPECT_EQ(last.camera_state[lost], status_t::CAMERA_STREAMING);
  for (const status_t& s : out.statuses) EXPECT_NE(s.camera_state[other], status_t::CAMERA_LOST);
  EXPECT_NEAR(frameRateHz(out.statuses, other, 1.0), rate_hz, rate_tolerance * rate_hz);
}

// ---------------------------------------------------------------------------------------------
// Aravis: two fake GigE Vision cameras on 127.0.0.1 and 127.0.0.2.

constexpr const char* kSerials[2] = {"E2E_SERIAL0", "E2E_SERIAL1"};
constexpr const char* kAddresses[2] = {"127.0.0.1", "127.0.0.2"};
constexpr int kFakeWidthPx = 320;
constexpr int kFakeHeightPx = 240;
/// Set through source.aravis.frame_rate_hz (the fake camera's default is 25 Hz). Slow enough
/// that on a loaded machine a camera's frames seldom reach the host more than the pairer's
/// 4 pending frames behind the other's (both sides of such frames are dropped).
constexpr double kFakeRateHz = 10.0;

/// arv-fake-gv-camera-0.8 sleeps through frame instants when its poll timeout wraps (Aravis 0.8;
/// docs/virtual_rig.md, "The waker"), which a real camera never does, and a short run then has
/// too few pairs. The tests keep the fake cameras awake as VirtualRig keeps its own: an empty
/// datagram to each one's GVCP port every 2 ms, which the camera reads as 0 bytes and ignores;
/// a frame is then served at most 2 ms late instead of a period.
class GvcpWaker {
 public:
  explicit GvcpWaker(const std::vector<std::string>& addresses)
      : socket_(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0)) {
    for (const std::string& address : addresses) {
      sockaddr_in target{};
      target.sin_family = AF_INET;
      target.sin_port = htons(3956);
      if (inet_pton(AF_INET, address.c_str(), &target.sin_addr) == 1) targets_.push_back(target);
    }
    thread_ = std::thread([this] {
      while (!stop_) {
        for (const sockaddr_in& target : targets_)
          ::sendto(socket_, nullptr, 0, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&target), sizeof target);
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
      }
    });
  }
  ~GvcpWaker() {
    stop_ = true;
    thread_.join();
    if (socket_ >= 0) ::close(socket_);
  }
  GvcpWaker(const GvcpWaker&) = delete;
  GvcpWaker& operator=(const GvcpWaker&) = delete;

 private:
  int socket_;
  std::vector<sockaddr_in> targets_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

class AravisDaemon : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_NE(std::getenv("FT_NETNS"), nullptr)
        << "run under tests/publish/netns_run.sh (ctest does): the fake cameras need a private "
           "network namespace";
    // netns_run.sh execs into this binary, so the parent (ctest) is outside the namespace.
    struct stat own {}, parent {};
    ASSERT_EQ(stat("/proc/self/ns/net", &own), 0);
    ASSERT_EQ(stat(("/proc/" + std::to_string(getppid()) + "/ns/net").c_str(), &parent), 0);
    ASSERT_NE(own.st_ino, parent.st_ino) << "refusing to add 127.0.0.2 to the host's lo";
    ASSERT_EQ(std::system("ip addr add 127.0.0.2/8 dev lo 2>/dev/null || ip addr show dev lo | grep -q 127.0.0.2"), 0)
        << "cannot add 127.0.0.2 to the namespace's lo";
    dir_ = freshDir("ft_e2e_aravis");
    for (int i = 0; i < 2; ++i) startFake(i);
    waker_ = std::make_unique<GvcpWaker>(std::vector<std::string>{kAddresses[0], kAddresses[1]});
    // Discovery, not a sleep: both cameras answer within a few hundred ms.
    for (int attempt = 0; attempt < 100; ++attempt) {
      for (int i = 0; i < 2; ++i)
        ASSERT_TRUE(fakes_[i]->running()) << "arv-fake-gv-camera-0.8 " << kSerials[i] << " exited: "
                                          << readText(dir_ / ("fake" + std::to_string(i) + ".log"));
      int found = 0;
      for (const AravisDeviceInfo& d : discoverAravisDevices())
        found += d.serial_number == kSerials[0] || d.serial_number == kSerials[1];
      if (found == 2) break;
      ASSERT_LT(attempt, 99) << "the fake cameras did not answer Aravis discovery within 10 s";
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    calibration_ = writeCalibration(dir_, kFakeWidthPx, kFakeHeightPx);
    // Free-running fake cameras at the same rate are in phase: each wakes on the multiples of
    // its frame period on the host clock they share and stamps the frame with that instant.
    // The daemon's host-time estimate of each frame, though, comes from each camera's own
    // ClockMapper fed with reception times, which on a loaded machine differ by more than the
    // default tolerance (2 ms) in the first seconds: a third of the pairs were lost with it.
    // A quarter period is what the pairer allows without ambiguity.
    config_ = writeFreeRunConfig("");
  }

  /// The free-running cameras' config, with `pipeline` lines added (indented by two) and
  /// `aravis` lines (indented by four).
  fs::path writeFreeRunConfig(const std::string& pipeline, const std::string& aravis = "") const {
    return writeConfig(dir_, "source:\n  aravis:\n    width_px: " + std::to_string(kFakeWidthPx) +
                                 "\n    height_px: " + std::to_string(kFakeHeightPx) +
                                 "\n    frame_rate_hz: " + std::to_string(kFakeRateHz) + "\n" + aravis +
                                 "lcm:\n  status_rate_hz: 5\npipeline:\n  pair_tolerance_ms: " +
                                 std::to_string(250.0 / kFakeRateHz) + "\n" + pipeline);
  }

  void startFake(int i) {
    fakes_[i] = std::make_unique<Child>(
        std::vector<std::string>{ARV_FAKE_GV_CAMERA, "-i", kAddresses[i], "-s", kSerials[i]},
        dir_ / ("fake" + std::to_string(i) + ".log"));
  }

  std::vector<std::string> command(double seconds) const {
    return daemonCommand(std::string("aravis:") + kSerials[0] + "," + kSerials[1], calibration_,
                         config_, dir_ / "out.lcmlog", seconds);
  }

  fs::path dir_, calibration_, config_;
  std::unique_ptr<Child> fakes_[2];
  std::unique_ptr<GvcpWaker> waker_;
};

void expectHealthyAravisRun(const Output& out) {
  expectConsistentRun(out);
  if (out.statuses.empty()) return;
  const status_t& last = out.statuses.back();
  for (int c = 0; c < 2; ++c) {
    SCOPED_TRACE("camera " + std::to_string(c));
    EXPECT_NEAR(frameRateHz(out.statuses, c, 1.0), kFakeRateHz, 0.25 * kFakeRateHz);
    EXPECT_EQ(last.frames_dropped[c], 0);
    EXPECT_EQ(last.incomplete[c], 0);
    EXPECT_EQ(last.missing_packets[c], 0);
  }
  // Nearly every frame of camera 0 finds its partner. Not all: the first and last frames of a
  // run may find no partner, and a frame that reaches the host more than 4 frames behind its
  // partner loses it (GvcpWaker keeps the fake cameras from skipping instants).
  EXPECT_GE(static_cast<double>(last.pairs_made), 0.9 * static_cast<double>(last.frames_received[0]));
  EXPECT_FALSE(last.desync);
}

TEST_F(AravisDaemon, TracksBothFakeCamerasAndExitsZeroAfterSeconds) {
  Child daemon(command(8.0), dir_ / "daemon.log");
  ASSERT_EQ(daemon.waitExit(std::chrono::seconds(30)), 0) << readText(dir_ / "daemon.log");
  const Output out = readOutput(dir_ / "out.lcmlog");
  expectHealthyAravisRun(out);
  ASSERT_FALSE(out.statuses.empty());
  const status_t& last = out.statuses.back();
  EXPECT_GE(last.uptime_s, 8.0);
  // 8 s at 10 Hz, less the start of acquisition (about 1 s).
  EXPECT_GE(last.pairs_made, 55);
  std::printf("aravis: %lld + %lld frames, %lld pairs, %zu poses, %lld unpaired, skew %lld us, "
              "rates %.1f / %.1f Hz in %.1f s\n",
              static_cast<long long>(last.frames_received[0]), static_cast<long long>(last.frames_received[1]),
              static_cast<long long>(last.pairs_made), out.poses.size(),
              static_cast<long long>(last.pairs_unpaired), static_cast<long long>(last.skew_us),
              frameRateHz(out.statuses, 0, 1.0), frameRateHz(out.statuses, 1, 1.0), last.uptime_s);
}

// Software trigger: the cameras expose only when the daemon fires their triggers, all at the
// same instant, so every frame finds its partner; without the daemon's trigger nothing arrives.
TEST_F(AravisDaemon, FiresTheSoftwareTriggerOfBothCameras) {
  config_ = writeConfig(dir_, "source:\n  aravis:\n    width_px: " + std::to_string(kFakeWidthPx) +
                                  "\n    height_px: " + std::to_string(kFakeHeightPx) +
                                  "\n    trigger: \"software\"\n    software_trigger_hz: " +
                                  std::to_string(kFakeRateHz) +
                                  "\nlcm:\n  status_rate_hz: 5\npipeline:\n  pair_tolerance_ms: " +
                                  std::to_string(250.0 / kFakeRateHz) + "\n");
  Child daemon(command(6.0), dir_ / "daemon.log");
  ASSERT_EQ(daemon.waitExit(std::chrono::seconds(30)), 0) << readText(dir_ / "daemon.log");
  const Output out = readOutput(dir_ / "out.lcmlog");
  expectConsistentRun(out);
  ASSERT_FALSE(out.statuses.empty());
  const status_t& last = out.statuses.back();
  for (int c = 0; c < 2; ++c) EXPECT_NEAR(frameRateHz(out.statuses, c, 1.0), kFakeRateHz, 0.25 * kFakeRateHz);
  EXPECT_GE(last.pairs_made, 30);
  // On a quiet machine every frame pairs (61 of 61 seen). A fake camera, though, stamps a frame
  // when its own thread gets round to the trigger, and on a loaded 2-core machine the two
  // processes do that up to tens of milliseconds apart, beyond the quarter-period tolerance
  // (44 of 61 seen once while a build ran beside it).
  EXPECT_GE(static_cast<double>(last.pairs_made), 0.6 * static_cast<double>(last.frames_received[0]));
}

TEST_F(AravisDaemon, SigtermMidRunExitsZeroWithAReadableLog) {
  Child daemon(command(0.0), dir_ / "daemon.log");
  // Running until the signal: wait for tracking to be under way, then stop it.
  ASSERT_TRUE(waitForText(dir_ / "daemon.log", "source aravis:", std::chrono::seconds(20)))
      << readText(dir_ / "daemon.log");
  std::this_thread::sleep_for(std::chrono::seconds(3));
  ASSERT_TRUE(daemon.running()) << readText(dir_ / "daemon.log");
  daemon.kill(SIGTERM);
  ASSERT_EQ(daemon.waitExit(std::chrono::seconds(20)), 0) << readText(dir_ / "daemon.log");
  EXPECT_NE(readText(dir_ / "daemon.log").find("stopped: clean"), std::string::npos);
  const Output out = readOutput(dir_ / "out.lcmlog");
  expectHealthyAravisRun(out);
  ASSERT_FALSE(out.statuses.empty());
  EXPECT_GT(out.statuses.back().pairs_made, 10);
}

TEST_F(AravisDaemon, LosingOneCameraKeepsItRunningAndLosingBothExitsOne) {
  // Camera 1 is tried again and again meanwhile (it never comes back); the daemon gives up once
  // both have been gone for a second.
  config_ = writeFreeRunConfig("  devices_lost_exit_ms: 1000\n");
  Child daemon(command(0.0), dir_ / "daemon.log");
  ASSERT_TRUE(waitForText(dir_ / "daemon.log", "source aravis:", std::chrono::seconds(20)))
      << readText(dir_ / "daemon.log");
  std::this_thread::sleep_for(std::chrono::seconds(3));
  fakes_[1]->kill(SIGKILL);
  const auto first_killed = Clock::now();
  // Aravis notices a vanished GigE camera when its heartbeat goes unanswered.
  ASSERT_TRUE(waitForText(dir_ / "daemon.log", "camera 1 (", std::chrono::seconds(30)))
      << readText(dir_ / "daemon.log");
  std::printf("aravis loss: camera 1 reported lost %.1f s after it was killed\n",
              std::chrono::duration<double>(Clock::now() - first_killed).count());
  EXPECT_NE(readText(dir_ / "daemon.log").find("device lost"), std::string::npos);
  std::this_thread::sleep_for(std::chrono::seconds(2));
  ASSERT_TRUE(daemon.running()) << "one camera lost must not stop the daemon\n" << readText(dir_ / "daemon.log");
  fakes_[0]->kill(SIGKILL);
  const auto killed = Clock::now();
  ASSERT_EQ(daemon.waitExit(std::chrono::seconds(40)), 1) << readText(dir_ / "daemon.log");
  std::printf("aravis loss: the daemon exited %.1f s after the last camera was killed\n",
              std::chrono::duration<double>(Clock::now() - killed).count());
  EXPECT_NE(readText(dir_ / "daemon.log").find("every camera was lost"), std::string::npos);

  const Output out = readOutput(dir_ / "out.lcmlog");
  expectConsistentRun(out);
  ASSERT_GE(out.statuses.size(), 10u);
  // From the loss of camera 1 on, its count stands still, camera 0's goes on, and no pair forms.
  const status_t& last = out.statuses.back();
  const auto lost = std::find_if(out.statuses.begin(), out.statuses.end(), [&](const status_t& s) {
    return s.frames_received[1] == last.frames_received[1];
  });
  ASSERT_NE(lost, out.statuses.end());
  EXPECT_GT(lost->frames_received[1], 10);
  EXPECT_GT(last.frames_received[0], lost->frames_received[0] + 10)
      << "camera 0 kept delivering while camera 1 was gone";
  EXPECT_LE(last.pairs_made, lost->pairs_made + 1);
  EXPECT_GT(last.pairs_unpaired, lost->pairs_unpaired + 10);
  std::printf("aravis loss: camera 1 stopped at %lld frames (%.1f s), camera 0 at %lld; pairs %lld, "
              "unpaired %lld\n",
              static_cast<long long>(last.frames_received[1]), lost->uptime_s,
              static_cast<long long>(last.frames_received[0]), static_cast<long long>(last.pairs_made),
              static_cast<long long>(last.pairs_unpaired));
}

// ---------------------------------------------------------------------------------------------
// V4L2: the device model behind /dev/video-ftmodel0 and 1, served by libftmodel_preload.so.

constexpr int kModelWidthPx = 160;
constexpr int kModelHeightPx = 120;
constexpr int kModelIntervalUs = 20'000;
constexpr double kModelRateHz = 1e6 / kModelIntervalUs;
const std::string kV4l2Source = "v4l2:/dev/video-ftmodel0,/dev/video-ftmodel1";

class V4l2Daemon : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fs::exists(FTMODEL_PRELOAD)) << FTMODEL_PRELOAD;
    ASSERT_TRUE(fs::exists(DQBUF_ENODEV_PRELOAD)) << DQBUF_ENODEV_PRELOAD;
    dir_ = freshDir("ft_e2e_v4l2");
    calibration_ = writeCalibration(dir_, kModelWidthPx, kModelHeightPx);
    // Both devices count frames from their own STREAMON, which the backend issues one device
    // after the other: their timestamps differ by that setup time, well inside 5 ms.
    config_ = writeConfig(dir_, "lcm:\n  status_rate_hz: 5\npipeline:\n  pair_tolerance_ms: 5\n");
  }

  std::map<std::string, std::string> environment(const std::string& preload) const {
    return {{"LD_PRELOAD", preload},
            {"FTMODEL_WIDTH", std::to_string(kModelWidthPx)},
            {"FTMODEL_HEIGHT", std::to_string(kModelHeightPx)},
            {"FTMODEL_INTERVAL_US", std::to_string(kModelIntervalUs)}};
  }

  int run(std::map<std::string, std::string> env, double seconds) {
    Child daemon(daemonCommand(kV4l2Source, calibration_, config_, dir_ / "out.lcmlog", seconds),
                 dir_ / "daemon.log", env);
    return daemon.waitExit(std::chrono::seconds(static_cast<int>(seconds) + 30));
  }

  fs::path dir_, calibration_, config_;
};

TEST_F(V4l2Daemon, PairsBothModelDevicesAndCountsTheirSequenceGaps) {
  auto env = environment(FTMODEL_PRELOAD);
  // Before the 50th delivered frame of each device, the sequence skips 3 numbers.
  env["FTMODEL_GAP"] = "50:3";
  ASSERT_EQ(run(env, 4.0), 0) << readText(dir_ / "daemon.log");
  const Output out = readOutput(dir_ / "out.lcmlog");
  expectConsistentRun(out);
  ASSERT_FALSE(out.statuses.empty());
  const status_t& last = out.statuses.back();
  for (int c = 0; c < 2; ++c) {
    SCOPED_TRACE("camera " + std::to_string(c));
    EXPECT_EQ(last.frames_dropped[c], 3);
    EXPECT_EQ(last.incomplete[c], 0);
    EXPECT_GT(last.frames_received[c], 100);
    // The model delivers frame k at (k + 1) intervals after STREAMON, never late for good.
    EXPECT_NEAR(frameRateHz(out.statuses, c, 1.0), kModelRateHz, 0.1 * kModelRateHz);
  }
  // The model's frames are never late, so every frame but the one in flight at the end pairs.
  EXPECT_GE(last.pairs_made, std::max(last.frames_received[0], last.frames_received[1]) - 1);
  EXPECT_FALSE(last.desync);
  std::printf("v4l2: %lld + %lld frames, %lld pairs, %zu poses, %lld unpaired, skew %lld us, "
              "dropped %lld / %lld\n",
              static_cast<long long>(last.frames_received[0]), static_cast<long long>(last.frames_received[1]),
              static_cast<long long>(last.pairs_made), out.poses.size(),
              static_cast<long long>(last.pairs_unpaired), static_cast<long long>(last.skew_us),
              static_cast<long long>(last.frames_dropped[0]), static_cast<long long>(last.frames_dropped[1]));
}

TEST_F(V4l2Daemon, UnpluggingOneDeviceKeepsTheDaemonRunningWithoutPairs) {
  auto env = environment(FTMODEL_PRELOAD);
  // The shim unplugs /dev/video-ftmodel0 once it delivered 40 frames.
  env["FTMODEL_UNPLUG_AFTER"] = "40";
  ASSERT_EQ(run(env, 3.0), 0) << readText(dir_ / "daemon.log");
  const std::string log = readText(dir_ / "daemon.log");
  EXPECT_NE(log.find("camera 0 (v4l2:/dev/video-ftmodel0): device lost"), std::string::npos) << log;
  const Output out = readOutput(dir_ / "out.lcmlog");
  expectConsistentRun(out);
  ASSERT_FALSE(out.statuses.empty());
  const status_t& last = out.statuses.back();
  EXPECT_EQ(last.frames_received[0], 40);
  EXPECT_GT(last.frames_received[1], 100);
  EXPECT_LE(last.pairs_made, 40);
  EXPECT_GE(last.pairs_made, 39);
}

TEST_F(V4l2Daemon, UnpluggingBothDevicesExitsOne) {
  // No reconnect attempt within the run (the preload would fail the reopened devices again):
  // this is the exit rule alone, once both have been lost for 200 ms.
  config_ = writeConfig(dir_, "lcm:\n  status_rate_hz: 5\npipeline:\n  pair_tolerance_ms: 5\n"
                              "  reconnect_initial_ms: 60000\n  reconnect_max_ms: 60000\n"
                              "  devices_lost_exit_ms: 200\n");
  auto env = environment(std::string(DQBUF_ENODEV_PRELOAD) + ":" + FTMODEL_PRELOAD);
  env["FTE2E_DQBUF_ENODEV_AFTER"] = "40";
  // Long enough that only the loss of the devices can end it.
  ASSERT_EQ(run(env, 60.0), 1) << readText(dir_ / "daemon.log");
  const std::string log = readText(dir_ / "daemon.log");
  EXPECT_NE(log.find("camera 0 (v4l2:/dev/video-ftmodel0): device lost"), std::string::npos) << log;
  EXPECT_NE(log.find("camera 1 (v4l2:/dev/video-ftmodel1): device lost"), std::string::npos) << log;
  EXPECT_NE(log.find("every camera was lost"), std::string::npos) << log;
  const Output out = readOutput(dir_ / "out.lcmlog");
  expectConsistentRun(out);
  ASSERT_FALSE(out.statuses.empty());
  const status_t& last = out.statuses.back();
  EXPECT_EQ(last.frames_received[0], 40);
  EXPECT_EQ(last.frames_received[1], 40);
  EXPECT_LT(last.uptime_s, 30.0);
}

// Issue 8, "Faults": /dev/video-ftmodel0 disappears (ENODEV from every call, ENOENT on open)
// after every 25 frames and comes back 200 ms later, 20 times; /dev/video-ftmodel1 runs on. The
// daemon must reopen it each time (backoff 100 ms, 200 ms: the second attempt finds it), report
// it LOST and then STREAMING, pair again (the devices share a trigger), and hold no more descriptors or memory after the 20th
// reconnect than after the 2nd.
constexpr int kReplugCycles = 20;
constexpr int kReplugFrames = 25;
constexpr int kReplugAbsentMs = 200;
// The first reconnect may still grow buffers that are reused later (log formatting, the
// pairer's and the pool's frames of a fresh size): the comparison starts at the second.
constexpr int kFootprintBaseline = 2;
/// Resident memory allowed to grow from the baseline to the last reconnect with the allocator
/// caches off (withoutAllocatorCaches): measured 0 KiB for GigE and 24 KiB for V4L2 over the 18
/// cycles, far below what one leaked set of V4L2 buffers (4 × 19 kB) or one leaked GigE stream
/// (16 buffers of 77 kB) per cycle would add.
constexpr long kRssSlackKib = 128;

/// The environment a leak test runs the daemon in: allocator caches that grow to a bound of
/// their own at a cycle of their own choosing are off, so that resident memory grows only with
/// what the program keeps. glibc opens a malloc arena per thread up to 8 x cores (measured: the
/// 2nd or the 3rd GigE reconnect adds 64-228 KiB, docs/reliability.md); GLib 2.74's slice
/// allocator keeps freed GObject chunks in magazines for reuse.
void withoutAllocatorCaches(std::map<std::string, std::string>& env) {
  env["MALLOC_ARENA_MAX"] = "1";
  env["G_SLICE"] = "always-malloc";
}

/// Every reconnect from kFootprintBaseline on holds as many descriptors as that one and at most
/// kRssSlackKib more resident memory. Prints reconnect 1, the baseline and the last.
void expectNoLeakAcrossReconnects(const char* what, const std::vector<ProcessFootprint>& at_reconnect) {
  ASSERT_GE(at_reconnect.size(), static_cast<std::size_t>(kFootprintBaseline));
  const ProcessFootprint& base = at_reconnect[kFootprintBaseline - 1];
  std::printf("%s: at reconnect 1/%d/%zu: %d/%d/%d fds, %ld/%ld/%ld KiB RSS\n", what, kFootprintBaseline,
              at_reconnect.size(), at_reconnect.front().fds, base.fds, at_reconnect.back().fds,
              at_reconnect.front().rss_kib, base.rss_kib, at_reconnect.back().rss_kib);
  for (std::size_t k = kFootprintBaseline; k <= at_reconnect.size(); ++k) {
    SCOPED_TRACE("reconnect " + std::to_string(k));
    const ProcessFootprint& now = at_reconnect[k - 1];
    EXPECT_GT(now.fds, 0);
    EXPECT_EQ(now.fds, base.fds) << "descriptors leak across reconnects";
    EXPECT_LE(now.rss_kib, base.rss_kib + kRssSlackKib) << "memory grows across reconnects";
  }
}

TEST_F(V4l2Daemon, ReconnectsADeviceThatComesBack20TimesWithoutLeaks) {
  auto env = environment(FTMODEL_PRELOAD);
  // A free-running device that comes back exposes at a phase of its own, mostly beyond the
  // pairing tolerance of the other's frames; a rig pairs because its cameras share a trigger.
  env["FTMODEL_SHARED_TRIGGER"] = "1";
  withoutAllocatorCaches(env);
  env["FTMODEL_REPLUG"] = "0:" + std::to_string(kReplugFrames) + ":" + std::to_string(kReplugAbsentMs) +
                          ":" + std::to_string(kReplugCycles);
  Child daemon(daemonCommand(kV4l2Source, calibration_, config_, dir_ / "out.lcmlog", 0.0), dir_ / "daemon.log", env);
  std::vector<ProcessFootprint> at_reconnect;
  const auto started = Clock::now();
  for (int k = 1; k <= kReplugCycles; ++k) {
    ASSERT_TRUE(waitForText(dir_ / "daemon.log", reconnectLine(k), std::chrono::seconds(20), std::chrono::milliseconds(10)))
        << "no reconnect " << k << "\n" << readText(dir_ / "daemon.log");
    // Right after the reconnect, the device streams for 25 frames (0.5 s): the same phase of
    // every cycle.
    at_reconnect.push_back(footprint(daemon.pid()));
  }
  const double cycle_s = std::chrono::duration<double>(Clock::now() - started).count() / kReplugCycles;
  // Frames of both devices after the last reconnect, then a clean stop.
  std::this_thread::sleep_for(std::chrono::seconds(1));
  ASSERT_TRUE(daemon.running()) << readText(dir_ / "daemon.log");
  daemon.kill(SIGTERM);
  ASSERT_EQ(daemon.waitExit(std::chrono::seconds(20)), 0) << readText(dir_ / "daemon.log");
  const std::string log = readText(dir_ / "daemon.log");
  EXPECT_EQ(log.find(reconnectLine(kReplugCycles + 1)), std::string::npos) << log;
  EXPECT_EQ(log.find("camera 1 (v4l2:/dev/video-ftmodel1): device lost"), std::string::npos) << log;

  std::printf("v4l2 reconnect: %.2f s per cycle\n", cycle_s);
  expectNoLeakAcrossReconnects("v4l2 reconnect", at_reconnect);

  const Output out = readOutput(dir_ / "out.lcmlog");
  expectReconnectedRun(out, 0, kReplugCycles, kModelRateHz, 0.1);
  ASSERT_FALSE(out.statuses.empty());
  const status_t& last = out.statuses.back();
  // Camera 1's frames while camera 0 was away went unpaired (at least 10 of them per absence
  // of at least 200 ms).
  EXPECT_GE(last.pairs_unpaired, kReplugCycles * kReplugAbsentMs * kModelRateHz / 1000);
  // Every frame the device delivered before each unplug reached the daemon, and the absences
  // are not counted as frames the device dropped.
  EXPECT_GE(last.frames_received[0], kReplugCycles * kReplugFrames);
  EXPECT_EQ(last.frames_dropped[0], 0);
  EXPECT_EQ(last.frames_dropped[1], 0);
  std::printf("v4l2 reconnect: frames %lld + %lld, pairs %lld, unpaired %lld, reconnects %lld\n",
              static_cast<long long>(last.frames_received[0]), static_cast<long long>(last.frames_received[1]),
              static_cast<long long>(last.pairs_made), static_cast<long long>(last.pairs_unpaired),
              static_cast<long long>(last.camera_reconnects[0]));
}

// Issue 8, "Faults", GigE Vision: the fake camera 1 is killed and started again on its address
// with its serial, 20 times; camera 0 streams throughout. The daemon notices each loss by the
// probe (docs/aravis.md, "Loss"): camera 1's stream silent for probe_after_ms, then a GVCP
// register read unanswered probe_attempts × probe_timeout_ms; it reopens the camera once it
// answers again (backoff from 100 ms), and holds no more descriptors or memory after the 20th
// reconnect than after the 2nd. Test settings, tighter than the defaults (1000 ms, 3 × 200 ms)
// so that 20 cycles fit in CI: 400 ms of silence is 4 periods of the 10 Hz fake camera, and
// loopback answers a live camera's read in well under a millisecond.
constexpr int kAravisCycles = 20;
constexpr const char* kAravisProbeSettings =
    "    probe_after_ms: 400\n    probe_timeout_ms: 100\n    probe_attempts: 3\n";

int countText(const fs::path& file, const std::string& text) {
  const std::string content = readText(file);
  int count = 0;
  for (auto at = content.find(text); at != std::string::npos; at = content.find(text, at + text.size())) ++count;
  return count;
}

TEST_F(AravisDaemon, ReconnectsACameraKilledAndRestartedOnItsAddress20TimesWithoutLeaks) {
  config_ = writeFreeRunConfig("", kAravisProbeSettings);
  std::map<std::string, std::string> env;
  withoutAllocatorCaches(env);
  Child daemon(command(0.0), dir_ / "daemon.log", env);
  ASSERT_TRUE(waitForText(dir_ / "daemon.log", "source aravis:", std::chrono::seconds(20)))
      << readText(dir_ / "daemon.log");
  std::this_thread::sleep_for(std::chrono::seconds(2));
  std::vector<ProcessFootprint> at_reconnect;
  double loss_total_s = 0.0, cycle_total_s = 0.0;
  for (int k = 1; k <= kAravisCycles; ++k) {
    SCOPED_TRACE("cycle " + std::to_string(k));
    const auto killed = Clock::now();
    fakes_[1]->kill(SIGKILL);
    const auto lost = [&] { return countText(dir_ / "daemon.log", "device lost") >= k; };
    while (!lost() && Clock::now() - killed < std::chrono::seconds(30))
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    ASSERT_TRUE(lost()) << readText(dir_ / "daemon.log");
    const double loss_s = std::chrono::duration<double>(Clock::now() - killed).count();
    startFake(1);
    ASSERT_TRUE(waitForText(dir_ / "daemon.log", reconnectLine(k), std::chrono::seconds(30),
                            std::chrono::milliseconds(10)))
        << readText(dir_ / "daemon.log") << readText(dir_ / "fake1.log");
    const double cycle_s = std::chrono::duration<double>(Clock::now() - killed).count();
    loss_total_s += loss_s;
    cycle_total_s += cycle_s;
    // A few paired frames after every return; the footprint at the same phase of every cycle.
    std::this_thread::sleep_for(std::chrono::seconds(1));
    at_reconnect.push_back(footprint(daemon.pid()));
    std::printf("aravis reconnect %d: lost %.2f s after the kill, reconnected %.2f s after it; %d fds, %ld KiB RSS\n",
                k, loss_s, cycle_s, at_reconnect.back().fds, at_reconnect.back().rss_kib);
    ASSERT_TRUE(daemon.running()) << readText(dir_ / "daemon.log");
  }
  daemon.kill(SIGTERM);
  ASSERT_EQ(daemon.waitExit(std::chrono::seconds(20)), 0) << readText(dir_ / "daemon.log");
  const std::string log = readText(dir_ / "daemon.log");
  EXPECT_EQ(countText(dir_ / "daemon.log", "camera 0 ("), 0) << "camera 0 was never lost\n" << log;
  EXPECT_EQ(log.find(reconnectLine(kAravisCycles + 1)), std::string::npos) << log;

  std::printf("aravis reconnect: mean %.2f s from the kill to the loss, %.2f s to the reconnect\n",
              loss_total_s / kAravisCycles, cycle_total_s / kAravisCycles);
  // Aravis's threads and sockets of each camera come and go with it.
  expectNoLeakAcrossReconnects("aravis reconnect", at_reconnect);

  const Output out = readOutput(dir_ / "out.lcmlog");
  expectReconnectedRun(out, 1, kAravisCycles, kFakeRateHz, 0.25);
  ASSERT_FALSE(out.statuses.empty());
  const status_t& last = out.statuses.back();
  EXPECT_EQ(last.frames_dropped[0], 0);
  std::printf("aravis reconnect: frames %lld + %lld, pairs %lld, unpaired %lld\n",
              static_cast<long long>(last.frames_received[0]), static_cast<long long>(last.frames_received[1]),
              static_cast<long long>(last.pairs_made), static_cast<long long>(last.pairs_unpaired));
}

}  // namespace
}  // namespace fingertrack
