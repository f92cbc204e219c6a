// The Aravis source against real Aravis: two arv-fake-gv-camera-0.8 processes (GigE Vision over
// UDP) on 127.0.0.1 and 127.0.0.2, in a private network namespace this binary creates by
// re-executing itself under `unshare -n`. Every test process starts and kills its own cameras.
#include <arv.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include "fingertrack/aravis/aravis_source.hpp"
#include "fingertrack/aravis/gvcp_probe.hpp"
#include "fingertrack/core/input_error.hpp"

namespace fingertrack {
namespace {

constexpr const char* kNetnsVariable = "FT_ARAVIS_TEST_NETNS";

ino_t netnsInode(const char* path) {
  struct stat st {};
  return stat(path, &st) == 0 ? st.st_ino : 0;
}

/// Runs before main: re-executes the binary in a private network namespace unless it is in one.
const bool kReexecuted = [] {
  if (std::getenv(kNetnsVariable) != nullptr) return true;
  std::ifstream cmdline("/proc/self/cmdline", std::ios::binary);
  const std::string all((std::istreambuf_iterator<char>(cmdline)), {});
  std::vector<std::string> args;
  for (std::size_t begin = 0; begin < all.size();) {
    const std::size_t end = all.find('\0', begin);
    args.push_back(all.substr(begin, end - begin));
    begin = end == std::string::npos ? all.size() : end + 1;
  }
  std::array<char, 4096> exe{};
  const ssize_t n = readlink("/proc/self/exe", exe.data(), exe.size() - 1);
  if (n <= 0 || args.empty()) {
    std::fprintf(stderr, "aravis_camera_test: cannot read its own command line\n");
    std::_Exit(1);
  }
  // Listing the tests (gtest_discover_tests at build time) needs no namespace.
  for (const std::string& a : args)
    if (a == "--gtest_list_tests") return false;
  args[0] = std::string(exe.data(), static_cast<std::size_t>(n));
  // Root gets a plain network namespace; anyone else one inside a user namespace, as root there.
  std::vector<char*> argv = {const_cast<char*>("unshare"),
                             const_cast<char*>(geteuid() == 0 ? "-n" : "-rn"),
                             const_cast<char*>("--")};
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  setenv(kNetnsVariable, "1", 1);
  execvp("unshare", argv.data());
  std::fprintf(stderr, "aravis_camera_test: cannot re-execute under `unshare -n`: %s\n",
               std::strerror(errno));
  std::_Exit(1);
}();

struct FakeCamera {
  const char* serial;
  const char* address;
  std::string deviceId() const { return std::string("Aravis-Fake-") + serial; }
};
constexpr std::array<FakeCamera, 2> kFakes = {{{"SERIAL0", "127.0.0.1"}, {"SERIAL1", "127.0.0.2"}}};
constexpr TimeNs kGrabTimeoutNs = 2'000'000'000;

/// The fake camera's stock image: pixel = ((x + y + frame) mod 255) · (1 + log10(exposure_us /
/// 10⁴)), saturated at 255 (arvfakecamera.c, gain 0). Returns the frame phase (frame mod 255)
/// that explains every pixel, or -1.
int testPatternPhase(const Image& image, double scale) {
  for (int phase = 0; phase < 255; ++phase) {
    bool all = true;
    for (int y = 0; y < image.height_px && all; ++y)
      for (int x = 0; x < image.width_px && all; ++x) {
        const double value = ((phase + x + y) % 255) * scale;
        const int expected = value > 255.0 ? 255 : static_cast<int>(value);
        all = image.row(y)[x] == expected;
      }
    if (all) return phase;
  }
  return -1;
}

class FakeCameraTest : public ::testing::Test {
 protected:
  // Fresh cameras for every test: a test's settings (a trigger, a region) stay in the camera.
  void SetUp() override { ASSERT_EQ(startFakeCameras(), "") << "fake cameras did not start"; }
  void TearDown() override {
    for (std::size_t i = 0; i < kFakes.size(); ++i) killFake(i);
  }

  /// Starts the fake cameras that are not running; `lost_packets_per_thousand` > 0 makes them
  /// drop that share of their GVSP packets (arv-fake-gv-camera-0.8 -r).
  static std::string startFakeCameras(int lost_packets_per_thousand = 0) {
    if (!kReexecuted || netnsInode("/proc/self/ns/net") == netnsInode("/proc/1/ns/net"))
      return "not in a private network namespace; refusing to add addresses to the host's lo";
    static bool network_ready = false;
    if (!network_ready) {
      if (std::system("ip link set lo up multicast on") != 0 ||
          std::system("ip addr add 127.0.0.2/8 dev lo") != 0)
        return "cannot set up lo with 127.0.0.2 in the private namespace (ip, root?)";
      network_ready = true;
    }
    for (std::size_t i = 0; i < kFakes.size(); ++i) {
      if (pids_[i] > 0) continue;
      const pid_t pid = fork();
      if (pid < 0) return "fork failed";
      if (pid == 0) {
        prctl(PR_SET_PDEATHSIG, SIGKILL);
        const int null = open("/dev/null", O_WRONLY);
        dup2(null, STDOUT_FILENO);
        const std::string lost = std::to_string(lost_packets_per_thousand);
        execlp("arv-fake-gv-camera-0.8", "arv-fake-gv-camera-0.8", "-i", kFakes[i].address,
               "-s", kFakes[i].serial, "-r", lost.c_str(), static_cast<char*>(nullptr));
        std::fprintf(stderr, "cannot run arv-fake-gv-camera-0.8 (package aravis-tools): %s\n",
                     std::strerror(errno));
        std::_Exit(127);
      }
      pids_[i] = pid;
    }
    // Discovery, not a sleep: both cameras answer within a few hundred ms.
    for (int attempt = 0; attempt < 100; ++attempt) {
      for (std::size_t i = 0; i < kFakes.size(); ++i) {
        int status = 0;
        if (waitpid(pids_[i], &status, WNOHANG) == pids_[i]) {
          pids_[i] = 0;
          return std::string("arv-fake-gv-camera-0.8 for ") + kFakes[i].serial +
                 " exited with status " + std::to_string(status);
        }
      }
      int found = 0;
      for (const AravisDeviceInfo& d : discoverAravisDevices())
        for (const FakeCamera& fake : kFakes) found += d.serial_number == fake.serial;
      if (found == static_cast<int>(kFakes.size())) return "";
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return "the fake cameras did not answer Aravis discovery within 10 s";
  }

  static void killFake(std::size_t i) {
    if (pids_[i] <= 0) return;
    kill(pids_[i], SIGTERM);
    waitpid(pids_[i], nullptr, 0);
    pids_[i] = 0;
  }

  static std::vector<std::string> serials() { return {kFakes[0].serial, kFakes[1].serial}; }

  static std::array<pid_t, 2> pids_;
};
std::array<pid_t, 2> FakeCameraTest::pids_{};

InputError startError(const std::vector<std::string>& names, const AravisOptions& options) {
  auto source = openAravisSource(names, options);
  try {
    source->start();
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "start() accepted " << source->spec();
  return InputError("", "", "", "");
}

TEST_F(FakeCameraTest, DiscoveryListsBothCamerasWithSerialIdAndAddress) {
  const std::vector<AravisDeviceInfo> devices = discoverAravisDevices();
  for (const FakeCamera& fake : kFakes) {
    bool found = false;
    for (const AravisDeviceInfo& d : devices)
      if (d.serial_number == fake.serial) {
        found = true;
        EXPECT_EQ(d.device_id, fake.deviceId());
        EXPECT_EQ(d.address, fake.address);
        EXPECT_EQ(d.protocol, "GigEVision");
      }
    EXPECT_TRUE(found) << fake.serial;
  }
}

TEST_F(FakeCameraTest, CamerasAreFoundBySerialDeviceIdAndAddress) {
  const std::vector<std::vector<std::string>> namings = {
      {kFakes[0].serial, kFakes[1].serial},
      {kFakes[0].deviceId(), kFakes[1].deviceId()},
      {kFakes[0].address, kFakes[1].address},
      {kFakes[1].address, kFakes[0].serial}};
  for (const auto& names : namings) {
    SCOPED_TRACE(names[0] + "," + names[1]);
    auto source = openAravisSource(names, {});
    EXPECT_TRUE(source->live());
    source->start();
    ASSERT_EQ(source->cameraCount(), 2);
    for (int i = 0; i < 2; ++i) {
      const AravisCameraSettings& s = source->settings(i);
      const FakeCamera& fake = names == namings[3] ? kFakes[1 - i] : kFakes[i];
      EXPECT_EQ(s.serial_number, fake.serial);
      EXPECT_EQ(s.device_id, fake.deviceId());
      EXPECT_EQ(source->camera(i).name(),
                "aravis:" + fake.deviceId() + " (" + fake.address + ")");
      CameraFrame frame;
      EXPECT_EQ(source->camera(i).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
      EXPECT_EQ(frame.camera, i);
    }
    source->stop();
  }
}

TEST_F(FakeCameraTest, FramesOfBothCamerasCarryTheTestPatternInOrder) {
  auto source = openAravisSource(serials(), {});
  TimeNs wall_before = 0;
  {
    timespec real{}, mono{};
    clock_gettime(CLOCK_REALTIME, &real);
    clock_gettime(CLOCK_MONOTONIC, &mono);
    wall_before = (real.tv_sec - mono.tv_sec) * 1'000'000'000LL + (real.tv_nsec - mono.tv_nsec);
  }
  source->start();
  EXPECT_NEAR(static_cast<double>(source->wallOffsetNs()), static_cast<double>(wall_before),
              1e8);  // the same clocks, read a moment apart
  constexpr int kFrames = 12;
  for (int i = 0; i < 2; ++i) {
    // The camera's own report: the fake's defaults, left alone.
    EXPECT_EQ(source->settings(i).width_px, 512);
    EXPECT_EQ(source->settings(i).height_px, 512);
    EXPECT_EQ(source->settings(i).pixel_format, "Mono8");
  }
  std::array<CameraFrame, 2> previous;
  std::array<CameraFrame, 2> frames;
  std::array<const std::uint8_t*, 2> memory{};
  for (int n = 0; n < kFrames; ++n) {
    for (int i = 0; i < 2; ++i) {
      SCOPED_TRACE("camera " + std::to_string(i) + " frame " + std::to_string(n));
      CameraFrame& frame = frames[static_cast<std::size_t>(i)];
      ASSERT_EQ(source->camera(i).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
      if (n == 0) memory[static_cast<std::size_t>(i)] = frame.image.pixels.data();
      EXPECT_EQ(frame.image.pixels.data(), memory[static_cast<std::size_t>(i)])
          << "the image memory is reused from frame to frame";
      EXPECT_EQ(frame.camera, i);
      EXPECT_EQ(frame.image.width_px, 512);
      EXPECT_EQ(frame.image.height_px, 512);
      EXPECT_EQ(frame.dropped_before, 0);
      const int phase = testPatternPhase(frame.image, 1.0);
      ASSERT_GE(phase, 0) << "not the fake camera's diagonal ramp";
      EXPECT_NE(frame.device_t_ns, kNoDeviceTime);
      EXPECT_LE(frame.t_ns, frame.arrival_t_ns);
      EXPECT_LT(frame.arrival_t_ns - frame.t_ns, 1'000'000'000) << "a clock mixed up";
      // The fake camera stamps frames with the host's CLOCK_REALTIME when it renders them, so
      // the mapped end of exposure is that stamp on CLOCK_MONOTONIC plus the transfer.
      const TimeNs exposure_ns = 10'000'000;  // the fake's default 10 ms
      const TimeNs rendered_ns = frame.device_t_ns - source->wallOffsetNs();
      EXPECT_NEAR(static_cast<double>(frame.t_ns + exposure_ns / 2),
                  static_cast<double>(rendered_ns), 20e6);
      if (n > 0) {
        const CameraFrame& before = previous[static_cast<std::size_t>(i)];
        EXPECT_EQ(frame.sequence, before.sequence + 1);
        EXPECT_GT(frame.device_t_ns, before.device_t_ns);
        EXPECT_GT(frame.t_ns, before.t_ns);
        // The ramp moves one step per frame of the camera: the content belongs to the sequence.
        EXPECT_EQ(phase, (testPatternPhase(before.image, 1.0) + 1) % 255);
      }
      previous[static_cast<std::size_t>(i)] = frame;
    }
  }
  for (int i = 0; i < 2; ++i) {
    const CameraStats stats = source->camera(i).stats();
    EXPECT_EQ(stats.frames, kFrames);
    EXPECT_EQ(stats.dropped, 0);
    EXPECT_EQ(stats.incomplete, 0);
    EXPECT_EQ(stats.missing_packets, 0);
    EXPECT_EQ(stats.resent_packets, 0);
  }
}

TEST_F(FakeCameraTest, SequenceStaysMonotonicAcrossTheBlockIdWrap) {
  // The fake camera's ids start near 65000: 1000 small frames at 1 kHz cross 65535.
  AravisOptions options;
  options.width_px = 64;
  options.height_px = 48;
  options.frame_rate_hz = 1000.0;
  options.buffer_count = 128;
  auto source = openAravisSource({kFakes[0].serial}, options);
  source->start();
  CameraFrame frame;
  ASSERT_EQ(source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  const std::int64_t first = frame.sequence;
  std::int64_t last = first;
  std::int64_t dropped = frame.dropped_before;
  int last_phase = testPatternPhase(frame.image, 1.0);
  for (int n = 0; n < 1000; ++n) {
    ASSERT_EQ(source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
    ASSERT_EQ(frame.image.width_px, 64);
    ASSERT_EQ(frame.image.height_px, 48);
    EXPECT_EQ(frame.sequence, last + 1 + frame.dropped_before);
    const int phase = testPatternPhase(frame.image, 1.0);
    EXPECT_EQ(phase, (last_phase + frame.sequence - last) % 255) << "frame " << frame.sequence;
    dropped += frame.dropped_before;
    last = frame.sequence;
    last_phase = phase;
  }
  EXPECT_GT(last, 65536) << "the run did not cross the 16-bit wrap; first id " << first;
  RecordProperty("dropped", static_cast<int>(dropped));
  EXPECT_EQ(source->camera(0).stats().dropped, dropped);
  EXPECT_EQ(source->camera(0).stats().frames, 1001);
}

TEST_F(FakeCameraTest, LostPacketsAreCountedAndDamagedFramesSkipped) {
  for (std::size_t i = 0; i < kFakes.size(); ++i) killFake(i);
  ASSERT_EQ(startFakeCameras(1), "");  // 0.1 % of the ~190 packets of a frame: ~10 in 50 frames
  AravisOptions options;
  options.frame_rate_hz = 100.0;
  auto source = openAravisSource({kFakes[0].serial}, options);
  source->start();
  CameraFrame frame;
  constexpr int kFrames = 50;
  std::int64_t dropped_before = 0;
  for (int n = 0; n < kFrames; ++n) {
    ASSERT_EQ(source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
    EXPECT_GE(testPatternPhase(frame.image, 1.0), 0) << "a damaged frame was handed out";
    dropped_before += frame.dropped_before;
  }
  const CameraStats stats = source->camera(0).stats();
  SCOPED_TRACE("missing " + std::to_string(stats.missing_packets) + " resent " +
               std::to_string(stats.resent_packets) + " incomplete " +
               std::to_string(stats.incomplete) + " dropped " + std::to_string(stats.dropped));
  RecordProperty("missing_packets", static_cast<int>(stats.missing_packets));
  RecordProperty("resent_packets", static_cast<int>(stats.resent_packets));
  RecordProperty("incomplete", static_cast<int>(stats.incomplete));
  EXPECT_EQ(stats.frames, kFrames);
  EXPECT_GT(stats.missing_packets, 0);
  // A lost packet is either resent (the frame is complete after all) or its frame is given up:
  // counted incomplete, skipped, and charged to the next frame's dropped_before.
  EXPECT_GT(stats.resent_packets + stats.incomplete, 0);
  EXPECT_EQ(dropped_before, stats.incomplete + stats.dropped);
}

TEST_F(FakeCameraTest, UnknownCameraIsAnInputErrorNamingIt) {
  const InputError e = startError({kFakes[0].serial, "NO-SUCH-CAMERA"}, {});
  EXPECT_EQ(e.file(), "aravis:SERIAL0,NO-SUCH-CAMERA");
  EXPECT_EQ(e.key(), "camera");
  EXPECT_EQ(e.value(), "NO-SUCH-CAMERA");
  EXPECT_NE(e.rule().find("SERIAL1"), std::string::npos) << "lists what it found: " << e.rule();
  EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos);

  const InputError twice = startError({kFakes[0].serial, kFakes[0].address}, {});
  EXPECT_EQ(twice.value(), kFakes[0].address);
  EXPECT_NE(twice.rule().find("same camera"), std::string::npos) << twice.rule();

  // An address nobody answers at is tried directly (no discovery) and refused.
  const InputError silent = startError({"127.0.0.9"}, {});
  EXPECT_EQ(silent.key(), "camera");
  EXPECT_EQ(silent.value(), "127.0.0.9");
}

TEST_F(FakeCameraTest, OptionsReachTheCameraAndReadBack) {
  AravisOptions options;
  options.width_px = 320;
  options.height_px = 240;
  options.exposure_us = 100'000.0;  // the fake camera's ramp doubles: 1 + log10(10)
  options.frame_rate_hz = 50.0;
  options.gain_db = 0.0;
  options.trigger = AravisTrigger{};
  options.packet_size_bytes = 1000;
  auto source = openAravisSource(serials(), options);
  source->start();
  for (int i = 0; i < 2; ++i) {
    const AravisCameraSettings& s = source->settings(i);
    EXPECT_EQ(s.width_px, 320);
    EXPECT_EQ(s.height_px, 240);
    EXPECT_DOUBLE_EQ(s.exposure_us, 100'000.0);
    EXPECT_DOUBLE_EQ(s.frame_rate_hz, 50.0);
    EXPECT_TRUE(s.trigger_known);
    EXPECT_EQ(s.trigger, AravisTrigger{});
    CameraFrame frame;
    ASSERT_EQ(source->camera(i).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
    EXPECT_EQ(frame.image.width_px, 320);
    EXPECT_EQ(frame.image.height_px, 240);
    EXPECT_GE(testPatternPhase(frame.image, 2.0), 0) << "exposure did not reach the sensor";
  }
  source->stop();

  // An independent connection sees what the source wrote.
  GError* error = nullptr;
  ArvCamera* camera = arv_camera_new(kFakes[1].address, &error);
  ASSERT_NE(camera, nullptr) << (error != nullptr ? error->message : "");
  EXPECT_EQ(arv_camera_get_integer(camera, "Width", &error), 320);
  EXPECT_EQ(arv_camera_get_integer(camera, "Height", &error), 240);
  EXPECT_DOUBLE_EQ(arv_camera_get_exposure_time(camera, &error), 100'000.0);
  EXPECT_DOUBLE_EQ(arv_camera_get_frame_rate(camera, &error), 50.0);
  EXPECT_STREQ(arv_camera_get_string(camera, "TriggerMode", &error), "Off");
  EXPECT_EQ(arv_camera_gv_get_packet_size(camera, &error), 1000);
  EXPECT_EQ(error, nullptr);
  if (error != nullptr) g_error_free(error);
  g_object_unref(camera);
}

TEST_F(FakeCameraTest, Mono16IsAcceptedAndConvertedToTheCameraSize) {
  AravisOptions options;
  options.pixel_format = "Mono16";
  auto source = openAravisSource({kFakes[0].serial}, options);
  source->start();
  EXPECT_EQ(source->settings(0).pixel_format, "Mono16");
  CameraFrame frame;
  ASSERT_EQ(source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  // The fake camera draws its ramp in Mono8 only; size and delivery are what is checked here
  // (the conversion itself is aravis_decoding_test's).
  EXPECT_EQ(frame.image.width_px, 512);
  EXPECT_EQ(frame.image.height_px, 512);
  EXPECT_EQ(frame.image.pixels.size(), 512u * 512u);
  EXPECT_EQ(source->camera(0).stats().incomplete, 0) << "two bytes a pixel fit the buffers";
}

TEST_F(FakeCameraTest, RefusedFeaturesAreInputErrorsAtStart) {
  struct Case {
    AravisOptions options;
    std::string key;
    std::string value;
  };
  std::vector<Case> cases(5);
  cases[0].options.width_px = 5000;  // the fake's Width is at most 2048
  cases[1].options.exposure_us = 1e9;
  cases[2].options.pixel_format = "Mono12";  // valid for fingertrack, not offered by the fake
  cases[3].options.trigger = AravisTrigger{AravisTrigger::Mode::kLine, 7};
  cases[4].options.frame_rate_hz = 5000.0;
  const std::array<std::array<const char*, 2>, 5> expected = {{{"SERIAL0.Width", "5000"},
                                                               {"SERIAL0.ExposureTime", "1000000000"},
                                                               {"SERIAL0.PixelFormat", "Mono12"},
                                                               {"SERIAL0.Trigger", "line:7"},
                                                               {"SERIAL0.AcquisitionFrameRate", "5000"}}};
  for (std::size_t i = 0; i < cases.size(); ++i) {
    cases[i].key = expected[i][0];
    cases[i].value = expected[i][1];
  }
  for (const Case& c : cases) {
    SCOPED_TRACE(c.key);
    const InputError e = startError({kFakes[0].serial, kFakes[1].serial}, c.options);
    EXPECT_EQ(e.file(), "aravis:SERIAL0,SERIAL1");
    EXPECT_EQ(e.key(), c.key);
    EXPECT_EQ(e.value(), c.value);
  }
  // Formats fingertrack cannot read are refused before any camera is touched.
  AravisOptions rgb;
  rgb.pixel_format = "RGB8";
  EXPECT_THROW(openAravisSource(serials(), rgb), InputError);
  // The failed starts released both cameras.
  auto source = openAravisSource(serials(), {});
  source->start();
  CameraFrame frame;
  EXPECT_EQ(source->camera(1).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
}

TEST_F(FakeCameraTest, SoftwareTriggerDeliversOneFramePerTrigger) {
  AravisOptions options;
  options.trigger = AravisTrigger{AravisTrigger::Mode::kSoftware, 0};
  auto source = openAravisSource(serials(), options);
  EXPECT_FALSE(source->fireSoftwareTrigger()) << "nothing to fire before start()";
  source->start();
  CameraFrame frame;
  for (int i = 0; i < 2; ++i)
    EXPECT_EQ(source->camera(i).grab(frame, 300'000'000), GrabStatus::kTimeout)
        << "a frame without a trigger";
  std::array<std::int64_t, 2> last{};
  for (int n = 0; n < 3; ++n) {
    ASSERT_TRUE(source->fireSoftwareTrigger());
    for (int i = 0; i < 2; ++i) {
      ASSERT_EQ(source->camera(i).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
      if (n > 0) {
        EXPECT_EQ(frame.sequence, last[static_cast<std::size_t>(i)] + 1);
      }
      last[static_cast<std::size_t>(i)] = frame.sequence;
      EXPECT_EQ(source->camera(i).grab(frame, 200'000'000), GrabStatus::kTimeout)
          << "more than one frame for one trigger";
    }
  }
  for (int i = 0; i < 2; ++i) EXPECT_EQ(source->camera(i).stats().frames, 3);
}

TEST_F(FakeCameraTest, StopReleasesTheCamerasForTheNextOpen) {
  auto first = openAravisSource(serials(), {});
  first->start();
  CameraFrame frame;
  ASSERT_EQ(first->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  first->stop();
  first->stop();
  EXPECT_EQ(first->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kDeviceLost);
  EXPECT_EQ(first->camera(0).stats().frames, 1);

  auto second = openAravisSource(serials(), {});
  second->start();
  for (int i = 0; i < 2; ++i)
    EXPECT_EQ(second->camera(i).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  second->stop();
  // And the first source can start again.
  first->start();
  EXPECT_EQ(first->camera(1).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
}

TEST_F(FakeCameraTest, StopEndsAGrabWaitingInAnotherThread) {
  AravisOptions options;
  options.trigger = AravisTrigger{AravisTrigger::Mode::kSoftware, 0};  // no frame will come
  auto source = openAravisSource({kFakes[0].serial}, options);
  source->start();
  GrabStatus status = GrabStatus::kFrame;
  std::thread grabber([&] {
    CameraFrame frame;
    do {
      status = source->camera(0).grab(frame, 100'000'000);
    } while (status == GrabStatus::kTimeout);
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  source->stop();
  grabber.join();
  EXPECT_EQ(status, GrabStatus::kDeviceLost);
}

/// Kills camera 1 and grabs from it until kDeviceLost (at most 30 s); camera 0 goes on.
void expectVanishedCameraLost(AravisSource& source, const std::function<void()>& kill_camera_1) {
  CameraFrame frame;
  ASSERT_EQ(source.camera(1).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  kill_camera_1();
  const auto killed = std::chrono::steady_clock::now();
  GrabStatus status = GrabStatus::kFrame;
  for (int attempt = 0; attempt < 60 && status != GrabStatus::kDeviceLost; ++attempt)
    status = source.camera(1).grab(frame, 500'000'000);
  EXPECT_EQ(status, GrabStatus::kDeviceLost);
  std::printf("lost %.2f s after the kill\n",
              std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count());
  EXPECT_EQ(source.camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame) << "the other camera goes on";
}

// The probe: a silent stream, then an unanswered GVCP read.
TEST_F(FakeCameraTest, AVanishedCameraEndsItsStream) {
  auto source = openAravisSource(serials(), {});
  source->start();
  expectVanishedCameraLost(*source, [] { killFake(1); });
}

// Without the probe, Aravis's heartbeat thread notices (about 6 s) and emits control-lost.
TEST_F(FakeCameraTest, AVanishedCameraEndsItsStreamThroughAravissHeartbeatWithTheProbeOff) {
  AravisOptions options;
  options.probe_after_ms = 0.0;
  auto source = openAravisSource(serials(), options);
  source->start();
  expectVanishedCameraLost(*source, [] { killFake(1); });
}

// GigE Vision lets a second client read registers: the probe sees who controls the camera.
TEST_F(FakeCameraTest, TheProbeTellsAControlledCameraFromAFreeOneAndAVanishedOne) {
  GvcpProbe probe;
  ASSERT_TRUE(probe.open(0, 0x7f000002));  // 127.0.0.2, camera 1
  constexpr TimeNs kTimeoutNs = 200'000'000;
  EXPECT_EQ(probe.askControl(kTimeoutNs, 5), GvcpProbe::Answer::kNotControlled) << "nobody opened it yet";
  auto source = openAravisSource(serials(), {});
  source->start();
  EXPECT_EQ(probe.askControl(kTimeoutNs, 5), GvcpProbe::Answer::kControlled);
  CameraFrame frame;
  EXPECT_EQ(source->camera(1).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame) << "the probe disturbs nothing";
  source->stop();
  EXPECT_EQ(probe.askControl(kTimeoutNs, 5), GvcpProbe::Answer::kNotControlled) << "stop() releases control";
  killFake(1);
  EXPECT_EQ(probe.askControl(kTimeoutNs, 2), GvcpProbe::Answer::kNoAnswer);
}

// Issue 8: the camera comes back on its address. reconnect() refuses while nothing answers,
// then opens the same camera with the same settings; frame numbers and counters go on.
TEST_F(FakeCameraTest, AVanishedCameraIsReopenedWithItsSettingsOnceItAnswersAgain) {
  AravisOptions options;
  options.width_px = 256;
  options.height_px = 128;
  options.pixel_format = "Mono16";
  auto source = openAravisSource(serials(), options);
  source->start();
  CameraStream& camera = source->camera(1);
  const AravisCameraSettings before = source->settings(1);
  CameraFrame frame;
  // A second of frames: the period the numbering continues with is their mean.
  ASSERT_EQ(camera.grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  const CameraFrame first = frame;
  for (int k = 1; k < 25; ++k) ASSERT_EQ(camera.grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  const CameraFrame last_before = frame;
  killFake(1);
  GrabStatus status = GrabStatus::kFrame;
  for (int attempt = 0; attempt < 60 && status != GrabStatus::kDeviceLost; ++attempt)
    status = camera.grab(frame, 500'000'000);
  ASSERT_EQ(status, GrabStatus::kDeviceLost);
  EXPECT_FALSE(camera.reconnect()) << "nothing answers on the camera's address";
  EXPECT_EQ(camera.grab(frame, kGrabTimeoutNs), GrabStatus::kDeviceLost);

  ASSERT_EQ(startFakeCameras(), "");
  ASSERT_TRUE(camera.reconnect());
  ASSERT_EQ(camera.grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  const AravisCameraSettings after = source->settings(1);
  EXPECT_EQ(after.device_id, before.device_id);
  EXPECT_EQ(after.width_px, 256);
  EXPECT_EQ(after.height_px, 128);
  EXPECT_EQ(after.pixel_format, "Mono16");
  EXPECT_EQ(frame.image.width_px, 256);
  EXPECT_EQ(frame.image.height_px, 128);
  // Numbered on from before the loss by the frame periods that passed, not from the new
  // process's first block id. A period is the mean of the frames before the loss: a loaded fake
  // camera skips a late frame without a gap in its ids, so its ids run slower than its 25 Hz.
  const double period_ns = static_cast<double>(last_before.t_ns - first.t_ns) /
                           static_cast<double>(last_before.sequence - first.sequence);
  EXPECT_NEAR(period_ns, 1e9 / before.frame_rate_hz, 0.25e9 / before.frame_rate_hz);
  const std::int64_t periods = std::llround(static_cast<double>(frame.t_ns - last_before.t_ns) / period_ns);
  EXPECT_GT(periods, 10) << "the loss took seconds";
  EXPECT_EQ(frame.sequence, last_before.sequence + periods);
  EXPECT_EQ(frame.dropped_before, 0);
  EXPECT_EQ(camera.stats().frames, 26) << "counters go on across the reconnect";
  EXPECT_EQ(camera.stats().dropped, 0);
  EXPECT_EQ(source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame)
      << "the other camera was not touched";
  source->stop();
  EXPECT_FALSE(camera.reconnect()) << "a stopped source stays stopped";
}

}  // namespace
}  // namespace fingertrack
