// ClockMapper against a simulated camera whose clock is offset by seconds and drifts, with
// transport delays that are exponential above a floor and occasionally milliseconds long.
#include "fingertrack/capture/clock_mapper.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <random>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack {
namespace {

struct SimCamera {
  double drift_ppm = 100.0;
  /// The drift changes at this rate (warming up).
  double drift_change_ppm_per_s = 0.0;
  double fps = 30.0;
  /// Delay = floor + exponential(mean_excess); outliers add 1..20 ms.
  TimeNs delay_floor_ns = 50'000;
  double mean_excess_ns = 150'000.0;
  double outlier_fraction = 0.02;
  std::int64_t device_origin_ns = 7'300'000'000;  // device counter at host time 0
  TimeNs host_start_ns = 1'000'000'000'000;

  std::mt19937_64 rng{42};
  std::int64_t frame = 0;

  TimeNs hostTime(std::int64_t k) const {
    return host_start_ns + static_cast<TimeNs>(std::llround(static_cast<double>(k) * 1e9 / fps));
  }
  std::int64_t deviceTime(TimeNs host) const {
    const double t = static_cast<double>(host - host_start_ns);
    const double drift = (drift_ppm + 0.5 * drift_change_ppm_per_s * t * 1e-9) * 1e-6;
    return device_origin_ns + static_cast<std::int64_t>(std::llround(t * (1.0 + drift)));
  }
  TimeNs delay() {
    std::exponential_distribution<double> excess(1.0 / mean_excess_ns);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    double d = static_cast<double>(delay_floor_ns) + excess(rng);
    if (unit(rng) < outlier_fraction) d += 1e6 + 19e6 * unit(rng);
    return static_cast<TimeNs>(d);
  }
};

struct Errors {
  double max_abs_ns = 0.0;
  int frames = 0;
};

/// Feeds `frames` frames; from frame `measure_from` on, records the error of the mapped time of
/// each frame right after it was observed (what a capture thread does).
Errors run(SimCamera& cam, ClockMapper& mapper, int frames, int measure_from) {
  Errors errors;
  for (int i = 0; i < frames; ++i, ++cam.frame) {
    const TimeNs host = cam.hostTime(cam.frame);
    const std::int64_t device = cam.deviceTime(host);
    mapper.observe(device, host + cam.delay());
    if (i >= measure_from) {
      errors.max_abs_ns = std::max(errors.max_abs_ns,
                                   std::abs(static_cast<double>(mapper.toHost(device) - host)));
      ++errors.frames;
    }
  }
  return errors;
}

ClockMapper mapperFor(const SimCamera& cam) {
  ClockMapperOptions options;
  options.min_latency_ns = cam.delay_floor_ns;
  return ClockMapper(options);
}

struct Case {
  double drift_ppm;
  double fps;
  double mean_excess_us;
};

class ClockMapperAccuracy : public ::testing::TestWithParam<Case> {};

// Every frame after 20 s, over 60 s of frames and ten seeds: the mapped time within 20 µs
// (30 µs when the mean delay excess is 450 µs and only 30 frames per second bound the
// envelope), the drift within 2 ppm.
TEST_P(ClockMapperAccuracy, MappedTimeAndDriftWithinBoundsAfter20s) {
  const double bound_ns = GetParam().mean_excess_us > 200.0 && GetParam().fps < 50.0 ? 30e3 : 20e3;
  double worst_ns = 0.0;
  for (unsigned seed = 1; seed <= 10; ++seed) {
    SimCamera cam;
    cam.rng.seed(seed);
    cam.drift_ppm = GetParam().drift_ppm;
    cam.fps = GetParam().fps;
    cam.mean_excess_ns = GetParam().mean_excess_us * 1e3;
    ClockMapper mapper = mapperFor(cam);
    const int settle = static_cast<int>(20 * cam.fps);
    const Errors errors = run(cam, mapper, static_cast<int>(60 * cam.fps), settle);
    ASSERT_TRUE(mapper.ready());
    EXPECT_LT(errors.max_abs_ns, bound_ns) << "seed " << seed << ", " << errors.frames << " frames";
    EXPECT_NEAR(mapper.driftPpm(), cam.drift_ppm, 2.0) << "seed " << seed;
    EXPECT_EQ(mapper.resets(), 0) << "delay outliers must not look like clock jumps";
    worst_ns = std::max(worst_ns, errors.max_abs_ns);
  }
  RecordProperty("worst_error_ns", static_cast<int>(worst_ns));
}

INSTANTIATE_TEST_SUITE_P(Cameras, ClockMapperAccuracy,
                         ::testing::Values(Case{100.0, 30.0, 150.0}, Case{-100.0, 30.0, 150.0},
                                           Case{100.0, 30.0, 450.0}, Case{-100.0, 100.0, 450.0},
                                           Case{0.0, 60.0, 50.0}, Case{-100.0, 30.0, 50.0}));

TEST(ClockMapper, FollowsADriftThatChanges) {
  // 100 → 106 ppm over 60 s, far faster than a camera warming up.
  SimCamera cam;
  cam.drift_change_ppm_per_s = 0.1;
  ClockMapper mapper = mapperFor(cam);
  const Errors errors = run(cam, mapper, 60 * 30, 20 * 30);
  EXPECT_LT(errors.max_abs_ns, 20'000.0);
  // The window (32 s) averages the drift over its span, centred 16 s back.
  EXPECT_NEAR(mapper.driftPpm(), 100.0 + 0.1 * (60.0 - 16.0), 1.0);
}

TEST(ClockMapper, ReadyOnlyAfterMinSegmentsAndIdentityBeforeAnyPair) {
  SimCamera cam;
  ClockMapper mapper = mapperFor(cam);
  EXPECT_FALSE(mapper.ready());
  EXPECT_EQ(mapper.toHost(123456789), 123456789);
  const int per_segment =
      static_cast<int>(static_cast<double>(mapper.options().segment_ns) * cam.fps / 1e9);
  // min_segments closed segments need one frame more than min_segments segments of frames.
  run(cam, mapper, per_segment * mapper.options().min_segments, 0);
  EXPECT_FALSE(mapper.ready());
  run(cam, mapper, 2, 0);
  EXPECT_TRUE(mapper.ready());
}

TEST(ClockMapper, DeviceClockResetReinitialisesAndRecovers) {
  SimCamera cam;
  ClockMapper mapper = mapperFor(cam);
  run(cam, mapper, 600, 0);
  ASSERT_TRUE(mapper.ready());
  cam.device_origin_ns = -cam.deviceTime(cam.hostTime(cam.frame)) + cam.device_origin_ns + 1000;
  // The counter restarts near zero: the next device time is below the last one.
  run(cam, mapper, 1, 0);
  EXPECT_EQ(mapper.resets(), 1);
  EXPECT_FALSE(mapper.ready());
  const Errors errors = run(cam, mapper, 1200, 600);
  EXPECT_TRUE(mapper.ready());
  EXPECT_LT(errors.max_abs_ns, 20'000.0);
  EXPECT_NEAR(mapper.driftPpm(), cam.drift_ppm, 2.0);
}

TEST(ClockMapper, ForwardJumpReinitialisesAfterJumpFramesAndRecovers) {
  SimCamera cam;
  ClockMapper mapper = mapperFor(cam);
  run(cam, mapper, 600, 0);
  ASSERT_TRUE(mapper.ready());
  cam.device_origin_ns += 5'000'000'000;
  run(cam, mapper, mapper.options().jump_frames - 1, 0);
  EXPECT_EQ(mapper.resets(), 0) << "fewer impossible pairs than jump_frames are outliers";
  run(cam, mapper, 1, 0);
  EXPECT_EQ(mapper.resets(), 1);
  const Errors errors = run(cam, mapper, 1200, 600);
  EXPECT_LT(errors.max_abs_ns, 20'000.0);
}

TEST(ClockMapper, ASingleImpossiblePairIsSetAsideNotAJump) {
  SimCamera cam;
  ClockMapper mapper = mapperFor(cam);
  run(cam, mapper, 600, 0);
  const TimeNs host = cam.hostTime(cam.frame++);
  mapper.observe(cam.deviceTime(host) + 50'000'000, host);  // one garbled device time
  EXPECT_EQ(mapper.rejected(), 1);
  const Errors errors = run(cam, mapper, 300, 0);
  EXPECT_EQ(mapper.resets(), 0);
  EXPECT_LT(errors.max_abs_ns, 20'000.0);
}

TEST(ClockMapper, InvalidOptionsAreInputErrors) {
  ClockMapperOptions options;
  options.window_segments = ClockMapper::kMaxSegments + 1;
  EXPECT_THROW(ClockMapper{options}, InputError);
  options = {};
  options.min_segments = 1;
  EXPECT_THROW(ClockMapper{options}, InputError);
}

}  // namespace
}  // namespace fingertrack
