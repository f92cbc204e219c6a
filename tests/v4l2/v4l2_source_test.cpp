// The V4L2 backend against the user-space device model (device_model.hpp) behind the V4l2Io
// seam: real memfd buffers mapped with the real mmap, the model's pattern as ground truth.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <ctime>
#include <memory>
#include <thread>

#include "device_model.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/v4l2/v4l2_source.hpp"

namespace fingertrack {
namespace {

using test::DeliveredFrame;
using test::DeviceModelConfig;
using test::V4l2DeviceModel;

constexpr const char* kDevice = "/dev/video-test0";
constexpr TimeNs kGrabTimeoutNs = 5'000'000'000;

TimeNs monotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<TimeNs>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

struct Rig {
  explicit Rig(const DeviceModelConfig& config, const V4l2Options& options = {}) {
    model->addDevice(kDevice, config);
    source = openV4l2Source({kDevice}, options, model);
  }
  std::shared_ptr<V4l2DeviceModel> model = std::make_shared<V4l2DeviceModel>();
  std::unique_ptr<FrameSource> source;
};

InputError startError(FrameSource& source) {
  try {
    source.start();
  } catch (const InputError& error) {
    return error;
  }
  ADD_FAILURE() << "start() accepted the device";
  return InputError("", "", "", "");
}

void expectReleased(const V4l2DeviceModel& model) {
  EXPECT_EQ(model.liveMappings(), 0) << "buffers left mapped";
  EXPECT_EQ(model.openFds(), 0) << "device left open";
}

// start() refuses the device with InputError(spec, key, value, rule naming `rule_mentions`) and
// leaves nothing open or mapped.
void expectStartRefused(const DeviceModelConfig& config, const V4l2Options& options,
                        const std::string& key, const std::string& value,
                        const std::string& rule_mentions) {
  Rig rig(config, options);
  const InputError error = startError(*rig.source);
  EXPECT_EQ(error.file(), std::string("v4l2:") + kDevice);
  EXPECT_EQ(error.key(), key);
  EXPECT_EQ(error.value(), value);
  EXPECT_NE(error.rule().find(rule_mentions), std::string::npos) << error.what();
  expectReleased(*rig.model);
}

// The next frame of `camera` is the model's pattern number `sequence` at that size.
void expectPatternFrame(FrameSource& source, CameraIndex camera, std::uint32_t sequence,
                        int width_px, int height_px) {
  CameraFrame frame;
  ASSERT_EQ(source.camera(camera).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  EXPECT_EQ(frame.camera, camera);
  EXPECT_EQ(frame.image.width_px, width_px);
  EXPECT_EQ(frame.image.height_px, height_px);
  EXPECT_EQ(frame.image.pixels, test::expectedGrey(sequence, width_px, height_px).pixels);
}

struct FormatCase {
  std::uint32_t fourcc;
  const char* name;
  std::uint32_t line_padding_bytes;
};

class EachFormat : public ::testing::TestWithParam<FormatCase> {};

TEST_P(EachFormat, StreamsThePatternAsGreyIntoReusedMemory) {
  DeviceModelConfig config;
  config.pixel_format = V4L2_PIX_FMT_GREY;
  config.line_padding_bytes = GetParam().line_padding_bytes;
  V4l2Options options;
  options.pixel_format = GetParam().name;
  Rig rig(config, options);
  rig.source->start();
  EXPECT_EQ(rig.model->format(kDevice).pixelformat, GetParam().fourcc);
  ASSERT_TRUE(rig.source->live());
  CameraStream& camera = rig.source->camera(0);
  EXPECT_EQ(camera.name(), std::string("v4l2:") + kDevice);

  CameraFrame frame;
  const std::uint8_t* first_pixels = nullptr;
  constexpr int kFrames = 12;
  for (int k = 0; k < kFrames; ++k) {
    ASSERT_EQ(camera.grab(frame, kGrabTimeoutNs), GrabStatus::kFrame) << "frame " << k;
    EXPECT_EQ(frame.sequence, k);
    EXPECT_EQ(frame.dropped_before, 0);
    EXPECT_EQ(frame.camera, 0);
    const Image expected = test::expectedGrey(static_cast<std::uint32_t>(k), 64, 48);
    ASSERT_EQ(frame.image.width_px, 64);
    ASSERT_EQ(frame.image.height_px, 48);
    ASSERT_EQ(frame.image.pixels, expected.pixels) << "frame " << k;
    if (k == 0) first_pixels = frame.image.pixels.data();
    EXPECT_EQ(frame.image.pixels.data(), first_pixels) << "image memory reallocated";
  }
  const CameraStats stats = camera.stats();
  EXPECT_EQ(stats.frames, kFrames);
  EXPECT_EQ(stats.dropped, 0);
  EXPECT_EQ(stats.incomplete, 0);
  rig.source->stop();
  expectReleased(*rig.model);
  rig.source->stop();  // idempotent
  EXPECT_EQ(camera.grab(frame, 0), GrabStatus::kDeviceLost);
}

INSTANTIATE_TEST_SUITE_P(V4l2, EachFormat,
                         ::testing::Values(FormatCase{V4L2_PIX_FMT_GREY, "GREY", 0},
                                           FormatCase{V4L2_PIX_FMT_Y16, "Y16", 0},
                                           FormatCase{V4L2_PIX_FMT_YUYV, "YUYV", 0},
                                           FormatCase{V4L2_PIX_FMT_GREY, "GREY", 12},
                                           FormatCase{V4L2_PIX_FMT_Y16, "Y16", 6},
                                           FormatCase{V4L2_PIX_FMT_YUYV, "YUYV", 4}),
                         [](const ::testing::TestParamInfo<FormatCase>& param_info) {
                           return std::string(param_info.param.name) + "_padding" +
                                  std::to_string(param_info.param.line_padding_bytes);
                         });

TEST(V4l2Negotiation, KeepsTheDriversReadableFormatAndSize) {
  DeviceModelConfig config;
  config.pixel_format = V4L2_PIX_FMT_YUYV;
  config.width_px = 160;
  config.height_px = 120;
  Rig rig(config);
  rig.source->start();
  EXPECT_EQ(rig.model->format(kDevice).pixelformat, V4L2_PIX_FMT_YUYV);
  expectPatternFrame(*rig.source, 0, 0, 160, 120);
}

TEST(V4l2Negotiation, PrefersY16OverYuyvWhenTheDriversFormatIsUnreadable) {
  DeviceModelConfig config;
  config.pixel_format = V4L2_PIX_FMT_MJPEG;
  config.formats = {V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_YUYV, V4L2_PIX_FMT_Y16};
  Rig rig(config);
  rig.source->start();
  EXPECT_EQ(rig.model->format(kDevice).pixelformat, V4L2_PIX_FMT_Y16);
  expectPatternFrame(*rig.source, 0, 0, 64, 48);
}

TEST(V4l2Negotiation, HonoursARequestedSize) {
  V4l2Options options;
  options.width_px = 320;
  options.height_px = 240;
  Rig rig(DeviceModelConfig{}, options);
  rig.source->start();
  EXPECT_EQ(rig.model->format(kDevice).width, 320u);
  EXPECT_EQ(rig.model->format(kDevice).height, 240u);
  expectPatternFrame(*rig.source, 0, 0, 320, 240);
}

TEST(V4l2Negotiation, RefusesASizeTheDriverChanges) {
  V4l2Options options;
  options.width_px = 100;
  options.height_px = 48;
  expectStartRefused(DeviceModelConfig{}, options, "width_px", "100", "offers 64x48");
}

TEST(V4l2Negotiation, RefusesAFormatTheDriverDoesNotOffer) {
  DeviceModelConfig config;
  config.pixel_format = V4L2_PIX_FMT_YUYV;
  config.formats = {V4L2_PIX_FMT_YUYV};
  V4l2Options options;
  options.pixel_format = "GREY";
  expectStartRefused(config, options, "pixel_format", "GREY", "answered YUYV");
}

TEST(V4l2Negotiation, RefusesADeviceWithNoReadableFormat) {
  DeviceModelConfig config;
  config.pixel_format = V4L2_PIX_FMT_MJPEG;
  config.formats = {V4L2_PIX_FMT_MJPEG};
  expectStartRefused(config, {}, "pixel_format", "MJPG", "offers MJPG");
}

TEST(V4l2Negotiation, RefusesAnUnknownFormatNameBeforeOpening) {
  V4l2Options options;
  options.pixel_format = "MJPG";
  try {
    openV4l2Source({kDevice}, options, std::make_shared<V4l2DeviceModel>());
    FAIL() << "MJPG accepted";
  } catch (const InputError& error) {
    EXPECT_EQ(error.key(), "pixel_format");
    EXPECT_EQ(error.value(), "MJPG");
  }
}

TEST(V4l2Negotiation, RefusesAMissingDevice) {
  auto model = std::make_shared<V4l2DeviceModel>();
  auto source = openV4l2Source({"/dev/video-nowhere"}, {}, model);
  const InputError error = startError(*source);
  EXPECT_EQ(error.key(), "device");
  EXPECT_EQ(error.value(), "/dev/video-nowhere");
}

TEST(V4l2Options, ValidateNamesEveryBrokenRule) {
  V4l2Options options;
  options.width_px = 640;
  options.buffer_count = 1;
  options.exposure_us = -5;
  options.pixel_format = "RGB3";
  options.frame_rate_hz = -1.0;
  std::vector<std::string> keys;
  for (const Violation& violation : options.validate()) keys.push_back(violation.key);
  EXPECT_EQ(keys, (std::vector<std::string>{"height_px", "pixel_format", "buffer_count",
                                            "exposure_us", "frame_rate_hz"}));
  EXPECT_TRUE(V4l2Options{}.validate().empty());
}

TEST(V4l2Drops, SequenceGapsCountExactly) {
  DeviceModelConfig config;
  config.sequence_gaps = {{3, 2}, {7, 5}};
  Rig rig(config);
  rig.source->start();
  CameraStream& camera = rig.source->camera(0);
  CameraFrame frame;
  const std::int64_t expected_sequences[] = {0, 1, 2, 5, 6, 7, 8, 14, 15, 16};
  const std::int64_t expected_dropped[] = {0, 0, 0, 2, 0, 0, 0, 5, 0, 0};
  for (int k = 0; k < 10; ++k) {
    ASSERT_EQ(camera.grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
    EXPECT_EQ(frame.sequence, expected_sequences[k]) << "frame " << k;
    EXPECT_EQ(frame.dropped_before, expected_dropped[k]) << "frame " << k;
    EXPECT_EQ(frame.image.pixels,
              test::expectedGrey(static_cast<std::uint32_t>(expected_sequences[k]), 64, 48).pixels);
  }
  EXPECT_EQ(camera.stats().dropped, 7);
  EXPECT_EQ(camera.stats().frames, 10);
}

TEST(V4l2Drops, DamagedBuffersAreIncompleteNotDropped) {
  DeviceModelConfig config;
  config.damaged_frames = {2, 3, 6};
  config.sequence_gaps = {{3, 4}};  // lost frames right before a damaged one still count
  Rig rig(config);
  rig.source->start();
  CameraStream& camera = rig.source->camera(0);
  CameraFrame frame;
  // Delivered sequences 0 1 [2] [7] 8 9 [10] 11 12: brackets mark the damaged ones.
  const std::int64_t expected_sequences[] = {0, 1, 8, 9, 11, 12};
  const std::int64_t expected_dropped[] = {0, 0, 4, 0, 0, 0};
  for (int k = 0; k < 6; ++k) {
    ASSERT_EQ(camera.grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
    EXPECT_EQ(frame.sequence, expected_sequences[k]) << "frame " << k;
    EXPECT_EQ(frame.dropped_before, expected_dropped[k]) << "frame " << k;
    EXPECT_EQ(frame.image.pixels,
              test::expectedGrey(static_cast<std::uint32_t>(expected_sequences[k]), 64, 48).pixels);
  }
  const CameraStats stats = camera.stats();
  EXPECT_EQ(stats.frames, 6);
  EXPECT_EQ(stats.incomplete, 3);
  EXPECT_EQ(stats.dropped, 4);
}

TEST(V4l2Unplug, PollErrorMidStreamIsDeviceLost) {
  Rig rig(DeviceModelConfig{});
  rig.source->start();
  CameraStream& camera = rig.source->camera(0);
  CameraFrame frame;
  for (int k = 0; k < 3; ++k) ASSERT_EQ(camera.grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  rig.model->unplug(kDevice);
  EXPECT_EQ(camera.grab(frame, kGrabTimeoutNs), GrabStatus::kDeviceLost);
  expectReleased(*rig.model);
  EXPECT_EQ(camera.grab(frame, kGrabTimeoutNs), GrabStatus::kDeviceLost);
  EXPECT_EQ(camera.stats().frames, 3);
  rig.source->stop();
}

// A device that goes away and comes back (issue 8): reconnect() refuses while it is absent,
// then reopens it with the settings start() applied, and the frame numbers go on by the frame
// periods that passed, not from the driver's new 0.
TEST(V4l2Reconnect, ReopensTheDeviceOnceBackAndNumbersOnByTheElapsedPeriods) {
  DeviceModelConfig config;
  config.frame_interval_ns = 10'000'000;
  V4l2Options options;
  options.width_px = 160;  // the model powers up at 64 × 48: the size must be set again
  options.height_px = 120;
  Rig rig(config, options);
  rig.source->start();
  CameraStream& camera = rig.source->camera(0);
  CameraFrame before;
  for (int k = 0; k < 3; ++k) ASSERT_EQ(camera.grab(before, kGrabTimeoutNs), GrabStatus::kFrame);
  EXPECT_EQ(before.sequence, 2);

  rig.model->unplug(kDevice);
  EXPECT_EQ(camera.grab(before, kGrabTimeoutNs), GrabStatus::kDeviceLost);
  EXPECT_FALSE(camera.reconnect()) << "the device is still away";
  expectReleased(*rig.model);

  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE(rig.model->replug(kDevice));
  ASSERT_TRUE(camera.reconnect());
  EXPECT_EQ(rig.model->format(kDevice).width, 160u);
  EXPECT_EQ(rig.model->format(kDevice).height, 120u);
  CameraFrame after;
  ASSERT_EQ(camera.grab(after, kGrabTimeoutNs), GrabStatus::kFrame);
  EXPECT_EQ(after.image.width_px, 160);
  EXPECT_EQ(after.image.height_px, 120);
  EXPECT_EQ(after.image.pixels, test::expectedGrey(0, 160, 120).pixels) << "the driver counts from 0 again";
  // At least 50 ms, i.e. 5 periods, passed; the number says how many.
  const std::int64_t periods = std::llround(static_cast<double>(after.t_ns - before.t_ns) / 1e7);
  EXPECT_GE(periods, 5);
  EXPECT_EQ(after.sequence, before.sequence + periods);
  EXPECT_EQ(after.dropped_before, 0);
  ASSERT_EQ(camera.grab(after, kGrabTimeoutNs), GrabStatus::kFrame);
  EXPECT_EQ(after.sequence, before.sequence + periods + 1);
  EXPECT_EQ(camera.stats().frames, 5);
  EXPECT_EQ(camera.stats().dropped, 0);

  rig.source->stop();
  expectReleased(*rig.model);
  EXPECT_FALSE(camera.reconnect()) << "a stopped source stays stopped";
  expectReleased(*rig.model);
}

// Forwards to the model but pulls the plug right before the n-th DQBUF, so the backend sees
// poll() say "readable" and then DQBUF fail with ENODEV.
class UnplugAtDequeue final : public V4l2Io {
 public:
  UnplugAtDequeue(std::shared_ptr<V4l2DeviceModel> model, int dequeue_count)
      : model_(std::move(model)), remaining_(dequeue_count) {}
  int open(const char* path, int flags) override { return model_->open(path, flags); }
  int close(int fd) override { return model_->close(fd); }
  int ioctl(int fd, unsigned long request, void* arg) override {
    if (request == VIDIOC_DQBUF && --remaining_ == 0) model_->unplug(kDevice);
    return model_->ioctl(fd, request, arg);
  }
  void* mmap(void* addr, std::size_t length, int prot, int flags, int fd, off_t offset) override {
    return model_->mmap(addr, length, prot, flags, fd, offset);
  }
  int munmap(void* addr, std::size_t length) override { return model_->munmap(addr, length); }
  int poll(pollfd* fds, nfds_t count, int timeout_ms) override {
    return model_->poll(fds, count, timeout_ms);
  }

 private:
  std::shared_ptr<V4l2DeviceModel> model_;
  int remaining_;
};

TEST(V4l2Unplug, EnodevFromDequeueIsDeviceLost) {
  auto model = std::make_shared<V4l2DeviceModel>();
  model->addDevice(kDevice, DeviceModelConfig{});
  auto source = openV4l2Source({kDevice}, {}, std::make_shared<UnplugAtDequeue>(model, 3));
  source->start();
  CameraFrame frame;
  EXPECT_EQ(source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  EXPECT_EQ(source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  EXPECT_EQ(source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kDeviceLost);
  expectReleased(*model);
}

TEST(V4l2Unplug, WakesAGrabWaitingInAnotherThread) {
  DeviceModelConfig config;
  config.frame_interval_ns = 3'600'000'000'000;  // no frame comes; only the unplug ends the wait
  Rig rig(config);
  rig.source->start();
  GrabStatus status = GrabStatus::kFrame;
  std::thread grabber([&] {
    CameraFrame frame;
    status = rig.source->camera(0).grab(frame, 600'000'000'000);
  });
  rig.model->unplug(kDevice);
  grabber.join();
  EXPECT_EQ(status, GrabStatus::kDeviceLost);
  expectReleased(*rig.model);
}

TEST(V4l2Stop, EndsAGrabWaitingInAnotherThread) {
  DeviceModelConfig config;
  config.frame_interval_ns = 3'600'000'000'000;
  Rig rig(config);
  rig.source->start();
  GrabStatus status = GrabStatus::kFrame;
  std::thread grabber([&] {
    CameraFrame frame;
    status = rig.source->camera(0).grab(frame, 600'000'000'000);
  });
  rig.source->stop();
  grabber.join();
  EXPECT_TRUE(status == GrabStatus::kTimeout || status == GrabStatus::kDeviceLost)
      << toString(status);
  expectReleased(*rig.model);
}

TEST(V4l2Timestamps, MonotonicStartOfFrameGainsHalfTheExposure) {
  DeviceModelConfig config;
  config.exposure_100us = 40;  // 4 ms
  Rig rig(config);
  rig.source->start();
  CameraFrame frame;
  for (int k = 0; k < 4; ++k) {
    ASSERT_EQ(rig.source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
    const DeliveredFrame delivered = rig.model->delivered(kDevice).back();
    EXPECT_EQ(frame.device_t_ns, delivered.timestamp_ns);
    EXPECT_EQ(frame.t_ns, delivered.timestamp_ns + 2'000'000);
    EXPECT_GE(frame.arrival_t_ns, delivered.timestamp_ns);
  }
}

TEST(V4l2Timestamps, MonotonicEndOfFrameLosesHalfTheExposureSetByOptions) {
  DeviceModelConfig config;
  config.timestamp_source = V4L2_BUF_FLAG_TSTAMP_SRC_EOF;
  V4l2Options options;
  options.exposure_us = 1000;
  Rig rig(config, options);
  rig.source->start();
  CameraFrame frame;
  ASSERT_EQ(rig.source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  const DeliveredFrame delivered = rig.model->delivered(kDevice).back();
  EXPECT_EQ(frame.t_ns, delivered.timestamp_ns - 500'000);
}

TEST(V4l2Timestamps, WithoutAnExposureControlTheTimestampIsKept) {
  DeviceModelConfig config;
  config.has_exposure_control = false;
  Rig rig(config);
  rig.source->start();
  CameraFrame frame;
  ASSERT_EQ(rig.source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  EXPECT_EQ(frame.t_ns, rig.model->delivered(kDevice).back().timestamp_ns);
}

TEST(V4l2Timestamps, AnExposureTheDriverCannotSetIsRefused) {
  DeviceModelConfig config;
  config.has_exposure_control = false;
  V4l2Options options;
  options.exposure_us = 2000;
  expectStartRefused(config, options, "exposure_us", "2000", "EXPOSURE_ABSOLUTE");
}

TEST(V4l2FrameRate, IsSetThroughTheFrameInterval) {
  V4l2Options options;
  options.frame_rate_hz = 250.0;
  Rig rig(DeviceModelConfig{}, options);
  rig.source->start();
  EXPECT_EQ(rig.model->frameIntervalNs(kDevice), 4'000'000);
  CameraFrame frame;
  for (int k = 0; k < 3; ++k) {
    ASSERT_EQ(rig.source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
  }
  const std::vector<DeliveredFrame> delivered = rig.model->delivered(kDevice);
  EXPECT_EQ(delivered[2].timestamp_ns - delivered[1].timestamp_ns, 4'000'000);
}

TEST(V4l2FrameRate, ADriverWithoutFrameIntervalsIsRefused) {
  DeviceModelConfig config;
  config.has_frame_interval = false;
  V4l2Options options;
  options.frame_rate_hz = 60.0;
  expectStartRefused(config, options, "frame_rate_hz", "60", "VIDIOC_S_PARM");
}

TEST(V4l2Timestamps, RawDeviceClockIsKeptAsDeviceTimeAndArrivalIsUsed) {
  DeviceModelConfig config;
  config.monotonic_timestamps = false;
  config.raw_clock_offset_ns = 1'000'000'000'000'000;
  Rig rig(config);
  rig.source->start();
  CameraFrame frame;
  for (int k = 0; k < 3; ++k) {
    const TimeNs before = monotonicNs();
    ASSERT_EQ(rig.source->camera(0).grab(frame, kGrabTimeoutNs), GrabStatus::kFrame);
    const TimeNs after = monotonicNs();
    EXPECT_EQ(frame.device_t_ns, rig.model->delivered(kDevice).back().timestamp_ns);
    EXPECT_EQ(frame.t_ns, frame.arrival_t_ns);
    EXPECT_GE(frame.arrival_t_ns, before);
    EXPECT_LE(frame.arrival_t_ns, after);
  }
}

TEST(V4l2Source, TwoDevicesAreTwoCamerasInOrder) {
  auto model = std::make_shared<V4l2DeviceModel>();
  DeviceModelConfig yuyv;
  yuyv.pixel_format = V4L2_PIX_FMT_YUYV;
  model->addDevice("/dev/video-a", DeviceModelConfig{});
  model->addDevice("/dev/video-b", yuyv);
  auto source = openV4l2Source({"/dev/video-a", "/dev/video-b"}, {}, model);
  ASSERT_EQ(source->cameraCount(), 2);
  EXPECT_EQ(source->camera(1).name(), "v4l2:/dev/video-b");
  timespec wall{};
  clock_gettime(CLOCK_REALTIME, &wall);
  const TimeNs offset = static_cast<TimeNs>(wall.tv_sec) * 1'000'000'000 + wall.tv_nsec - monotonicNs();
  source->start();
  EXPECT_NEAR(static_cast<double>(source->wallOffsetNs()), static_cast<double>(offset), 1e9);
  for (CameraIndex camera = 0; camera < 2; ++camera) expectPatternFrame(*source, camera, 0, 64, 48);
  source->stop();
  expectReleased(*model);
}

}  // namespace
}  // namespace fingertrack
