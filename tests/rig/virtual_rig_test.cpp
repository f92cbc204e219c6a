// The virtual rig: its fill callback puts the simulator's exact image bytes, frame ids and device
// timestamps into the fake camera's buffers (a bare ArvFakeCamera, no network), and the served
// rig reaches the daemon's Aravis source byte for byte over GigE Vision on 127.0.0.1 and
// 127.0.0.2. ctest runs this binary under tests/publish/netns_run.sh (a private network
// namespace); the served tests add 127.0.0.2 to its lo.
#include <arv.h>
#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "fingertrack/aravis/aravis_source.hpp"
#include "fingertrack/rig/virtual_rig.hpp"
#include "fingertrack/sim/simulator.hpp"

namespace fingertrack {
namespace {

constexpr int kWidthPx = 160;
constexpr int kHeightPx = 128;

VirtualRigOptions smallRig() {
  VirtualRigOptions o;
  // Sweeps from the first frame on: every frame differs from the one before.
  o.scenario = "fast";
  o.width_px = kWidthPx;
  o.height_px = kHeightPx;
  o.fps_hz = 100.0;
  o.ring_frames = 8;
  return o;
}

/// What the rig must serve, built here from the options alone: the scenario at the cameras'
/// whole-µs period, on the simulated rig at the chosen size.
class Reference {
 public:
  explicit Reference(const VirtualRigOptions& o) {
    sim::ScenarioSpec spec = sim::scenarioByName(o.scenario);
    spec.fps = 1e6 / static_cast<double>(o.periodUs());
    sim::SimRigOptions rig;
    rig.width_px = o.width_px;
    rig.height_px = o.height_px;
    simulator_ = std::make_unique<sim::Simulator>(sim::makeRig(rig), GloveModel{}, spec);
  }
  const Image& image(std::int64_t index, CameraIndex camera) {
    if (index != rendered_)
      simulator_->render(static_cast<int>(index % simulator_->frameCount()), images_, truth_);
    rendered_ = index;
    return images_[static_cast<std::size_t>(camera)];
  }

 private:
  std::unique_ptr<sim::Simulator> simulator_;
  std::vector<Image> images_;
  sim::FrameTruth truth_;
  std::int64_t rendered_ = -1;
};

std::int64_t wallNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

/// A bare fake camera (no network) attached to `rig` as camera `index`.
struct BareCamera {
  BareCamera(VirtualRig& rig, CameraIndex index, const char* serial)
      : camera(arv_fake_camera_new_full(serial, nullptr)) {
    rig.attach(camera, index);
  }
  ~BareCamera() { g_object_unref(camera); }
  BareCamera(const BareCamera&) = delete;
  BareCamera& operator=(const BareCamera&) = delete;

  struct Filled {
    std::int64_t index = -1;
    std::uint64_t timestamp_ns = 0;
    std::vector<std::uint8_t> pixels;
    guint32 packet_size = 0;
    ArvBufferStatus status = ARV_BUFFER_STATUS_UNKNOWN;
  };
  Filled fill() {
    ArvBuffer* buffer = arv_buffer_new(static_cast<size_t>(kWidthPx) * kHeightPx, nullptr);
    Filled f;
    arv_fake_camera_fill_buffer(camera, buffer, &f.packet_size);
    f.status = arv_buffer_get_status(buffer);
    f.index = static_cast<std::int64_t>(arv_buffer_get_frame_id(buffer)) - 1;
    f.timestamp_ns = arv_buffer_get_timestamp(buffer);
    const auto* data = static_cast<const std::uint8_t*>(arv_buffer_get_image_data(buffer, nullptr));
    f.pixels.assign(data, data + static_cast<std::ptrdiff_t>(kWidthPx) * kHeightPx);
    g_object_unref(buffer);
    return f;
  }

  ArvFakeCamera* camera;
};

TEST(VirtualRigFill, ServesTheSimulatorsFramesOnTheFrameInstantsOfTheClock) {
  const VirtualRigOptions options = smallRig();
  VirtualRig rig(options);
  rig.startRendering();
  BareCamera cameras[2] = {{rig, 0, "FILL0"}, {rig, 1, "FILL1"}};
  Reference reference(options);
  const std::int64_t period_ns = rig.periodNs();
  ASSERT_EQ(period_ns, 10'000'000);

  // Past the ring (8 sets) several times, so the render thread has to keep up.
  std::int64_t last_index = -1, epoch_ns = 0;
  int frames = 0;
  for (int step = 0; step < 40; ++step) {
    for (CameraIndex c = 0; c < 2; ++c) {
      SCOPED_TRACE("step " + std::to_string(step) + " camera " + std::to_string(c));
      const std::int64_t before_ns = wallNowNs();
      const BareCamera::Filled f = cameras[c].fill();
      const std::int64_t after_ns = wallNowNs();
      ASSERT_EQ(f.status, ARV_BUFFER_STATUS_SUCCESS);
      EXPECT_EQ(f.packet_size, static_cast<guint32>(options.packet_size_bytes));
      if (epoch_ns == 0) {
        // The first frame starts the sim clock on the frame instant it falls in.
        epoch_ns = static_cast<std::int64_t>(f.timestamp_ns);
        EXPECT_EQ(f.index, 0);
        EXPECT_EQ(epoch_ns % period_ns, 0);
        EXPECT_LE(epoch_ns, after_ns);
        EXPECT_GT(epoch_ns, before_ns - period_ns);
      }
      // The frame of the instant the fill ran at, stamped with that instant.
      EXPECT_GE(f.index, (before_ns - epoch_ns) / period_ns);
      EXPECT_LE(f.index, (after_ns - epoch_ns) / period_ns);
      EXPECT_GE(f.index, last_index);
      EXPECT_EQ(static_cast<std::int64_t>(f.timestamp_ns), epoch_ns + f.index * period_ns);
      EXPECT_EQ(static_cast<std::int64_t>(f.timestamp_ns), rig.deviceTimeNs(f.index));
      const Image& expected = reference.image(f.index, c);
      ASSERT_EQ(expected.pixels.size(), f.pixels.size());
      EXPECT_TRUE(f.pixels == expected.pixels) << "frame " << f.index << " differs from the simulator's";
      last_index = f.index;
      ++frames;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(7));
  }
  EXPECT_GT(last_index, 3 * options.ring_frames);
  EXPECT_EQ(rig.lastIndexServed(), last_index);
  // The two cameras' images of one instant differ (two views), and the scene moves.
  EXPECT_NE(reference.image(last_index, 0).pixels, reference.image(last_index, 1).pixels);
  const std::vector<std::uint8_t> first = reference.image(0, 0).pixels;
  EXPECT_NE(first, reference.image(last_index, 0).pixels);
  EXPECT_EQ(rig.stats(0).frames + rig.stats(1).frames, frames);
  EXPECT_EQ(rig.stats(0).size_mismatches, 0);
}

TEST(VirtualRigFill, SoftwareTriggersNumberFramesForBothCamerasTogether) {
  VirtualRigOptions options = smallRig();
  options.trigger = RigTrigger::kSoftware;
  VirtualRig rig(options);
  rig.startRendering();
  BareCamera cameras[2] = {{rig, 0, "TRIG0"}, {rig, 1, "TRIG1"}};
  Reference reference(options);
  // One trigger reaches both cameras: one frame.
  const BareCamera::Filled a0 = cameras[0].fill();
  const BareCamera::Filled a1 = cameras[1].fill();
  EXPECT_EQ(a0.index, 0);
  EXPECT_EQ(a1.index, 0);
  EXPECT_EQ(a0.timestamp_ns, a1.timestamp_ns);
  // Two triggers seen by camera 0 only, then camera 1 sees the second: it shows the frame of
  // that trigger, not the one it missed.
  const BareCamera::Filled b0 = cameras[0].fill();
  const BareCamera::Filled c0 = cameras[0].fill();
  const BareCamera::Filled c1 = cameras[1].fill();
  EXPECT_EQ(b0.index, 1);
  EXPECT_EQ(c0.index, 2);
  EXPECT_EQ(c1.index, 2);
  EXPECT_EQ(static_cast<std::int64_t>(c1.timestamp_ns), rig.deviceTimeNs(2));
  EXPECT_EQ(rig.deviceTimeNs(2) - rig.deviceTimeNs(0), 2 * rig.periodNs());
  EXPECT_TRUE(c1.pixels == reference.image(2, 1).pixels);
  EXPECT_TRUE(c0.pixels == reference.image(2, 0).pixels);
  // A trigger more than half a period later is a new frame for every camera.
  std::this_thread::sleep_for(std::chrono::nanoseconds(rig.periodNs()));
  EXPECT_EQ(cameras[1].fill().index, 3);
}

TEST(VirtualRigFill, TruthFileHasOneLinePerServedFrameWithItsDeviceTime) {
  const VirtualRigOptions options = smallRig();
  VirtualRig rig(options);
  rig.startRendering();
  BareCamera camera(rig, 0, "TRUTH0");
  BareCamera::Filled f;
  while ((f = camera.fill()).index < 5) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const std::string path = std::string(std::getenv("TMPDIR") ? std::getenv("TMPDIR") : "/tmp") +
                           "/rig_truth_" + std::to_string(getpid()) + ".csv";
  rig.writeTruth(path);
  std::FILE* file = std::fopen(path.c_str(), "r");
  ASSERT_NE(file, nullptr);
  char line[8192];
  std::vector<std::string> lines;
  while (std::fgets(line, sizeof line, file) != nullptr) lines.emplace_back(line);
  std::fclose(file);
  std::remove(path.c_str());
  ASSERT_EQ(static_cast<std::int64_t>(lines.size()), f.index + 2);  // header + frames 0..index
  EXPECT_EQ(lines[0].rfind("index,t_ns,p0_x", 0), 0u);
  for (std::int64_t k = 0; k <= f.index; ++k) {
    const std::string prefix = std::to_string(k) + "," + std::to_string(rig.deviceTimeNs(k)) + ",";
    EXPECT_EQ(lines[static_cast<std::size_t>(k + 1)].rfind(prefix, 0), 0u) << lines[static_cast<std::size_t>(k + 1)];
  }
}

// ---------------------------------------------------------------------------------------------
// Served over GigE Vision: the daemon's AravisSource in the same process.

class ServedRig : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_NE(std::getenv("FT_NETNS"), nullptr)
        << "run under tests/publish/netns_run.sh (ctest does): the cameras need a private network namespace";
    struct stat own {}, parent {};
    ASSERT_EQ(stat("/proc/self/ns/net", &own), 0);
    ASSERT_EQ(stat(("/proc/" + std::to_string(getppid()) + "/ns/net").c_str(), &parent), 0);
    ASSERT_NE(own.st_ino, parent.st_ino) << "refusing to add 127.0.0.2 to the host's lo";
    ASSERT_EQ(std::system("ip addr add 127.0.0.2/8 dev lo 2>/dev/null || ip addr show dev lo | grep -q 127.0.0.2"), 0)
        << "cannot add 127.0.0.2 to the namespace's lo";
  }

  struct Received {
    int frames[2] = {0, 0};
    int mismatched = 0;
    CameraStats stats[2];
  };

  /// Serves `options`, grabs `count` frames of each camera through AravisSource and checks each
  /// against the simulator's frame of its block id.
  static Received serveAndGrab(const VirtualRigOptions& options, int count) {
    VirtualRig rig(options);
    rig.start();
    AravisOptions aravis;
    aravis.packet_size_bytes = options.packet_size_bytes;
    auto source = openAravisSource(options.serials, aravis);
    source->start();
    Reference reference(options);
    Received r;
    CameraFrame frame;
    for (int round = 0; round < 20 * count && (r.frames[0] < count || r.frames[1] < count); ++round) {
      for (CameraIndex c = 0; c < 2; ++c) {
        if (r.frames[c] >= count) continue;
        const GrabStatus status = source->camera(c).grab(frame, 2'000'000'000);
        if (status != GrabStatus::kFrame) {
          ADD_FAILURE() << "camera " << c << ": " << toString(status);
          continue;
        }
        // Frame ids are served frame + 1 and this stays far below their 16-bit wrap.
        const std::int64_t index = frame.sequence - 1;
        EXPECT_EQ(frame.device_t_ns, rig.deviceTimeNs(index)) << "camera " << c << " frame " << index;
        if (frame.image.pixels != reference.image(index, c).pixels) ++r.mismatched;
        ++r.frames[c];
      }
    }
    for (CameraIndex c = 0; c < 2; ++c) r.stats[c] = source->camera(c).stats();
    source->stop();
    EXPECT_EQ(rig.stats(0).size_mismatches + rig.stats(1).size_mismatches, 0);
    EXPECT_EQ(rig.stats(0).packet_size_bytes, options.packet_size_bytes);
    rig.stop();
    return r;
  }
};

TEST_F(ServedRig, AravisSourceReceivesTheSimulatorsFramesByteExact) {
  VirtualRigOptions options = smallRig();
  options.width_px = 320;
  options.height_px = 256;
  const Received r = serveAndGrab(options, 40);
  EXPECT_EQ(r.frames[0], 40);
  EXPECT_EQ(r.frames[1], 40);
  EXPECT_EQ(r.mismatched, 0);
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(r.stats[c].incomplete, 0);
    EXPECT_EQ(r.stats[c].missing_packets, 0);
  }
}

TEST_F(ServedRig, LostPacketsMakeIncompleteBuffersThatAreNeverDelivered) {
  VirtualRigOptions options = smallRig();
  options.width_px = 320;
  options.height_px = 256;
  // 11 packets a frame: about a third of the frames lose one.
  options.packet_loss = 0.03;
  const Received r = serveAndGrab(options, 30);
  EXPECT_EQ(r.frames[0], 30);
  EXPECT_EQ(r.frames[1], 30);
  // What was delivered is whole: a frame that lost a packet never reaches the tracker.
  EXPECT_EQ(r.mismatched, 0);
  for (int c = 0; c < 2; ++c) {
    EXPECT_GT(r.stats[c].incomplete, 0) << "camera " << c;
    EXPECT_GT(r.stats[c].missing_packets, 0) << "camera " << c;
  }
}

}  // namespace
}  // namespace fingertrack
