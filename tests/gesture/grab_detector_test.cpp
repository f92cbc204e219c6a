#include "fingertrack/gesture/grab_detector.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>
#include <vector>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack {
namespace {

constexpr double kFps = 120.0;
constexpr double kFramePeriodS = 1.0 / kFps;

TimeNs toNs(double seconds) { return std::llround(seconds * 1e9); }
double toSeconds(TimeNs t) { return static_cast<double>(t) * 1e-9; }

/// A fingertip that moves, so that an event's position identifies its frame.
Vec3 tipAt(double t_s) { return {0.1 + 0.05 * t_s, 0.2 - 0.02 * t_s, 0.5 + 0.01 * std::sin(t_s)}; }

struct Frame {
  double t_s;
  double alpha_deg;
  bool valid = true;
};

struct Recorded {
  Frame frame;
  GrabDetector::Output output;
};

std::vector<Recorded> run(GrabDetector& detector, const std::vector<Frame>& frames) {
  std::vector<Recorded> recorded;
  for (const Frame& f : frames) {
    const double alpha = std::isnan(f.alpha_deg) ? f.alpha_deg : degToRad(f.alpha_deg);
    recorded.push_back({f, detector.update(toNs(f.t_s), alpha, tipAt(f.t_s), f.valid)});
  }
  return recorded;
}

std::vector<GrabEvent> eventsOf(const std::vector<Recorded>& recorded) {
  std::vector<GrabEvent> events;
  for (const Recorded& r : recorded) {
    if (r.output.event.type != GrabEventType::kNone) events.push_back(r.output.event);
  }
  return events;
}

/// The tip position fed to the detector on the frame at t_ns.
Vec3 tipFedAt(const std::vector<Recorded>& recorded, TimeNs t_ns) {
  for (const Recorded& r : recorded) {
    if (toNs(r.frame.t_s) == t_ns) return tipAt(r.frame.t_s);
  }
  return Vec3::Constant(std::nan(""));
}

std::vector<Frame> sample(double start_s, double duration_s,
                          const std::function<double(double)>& alpha_deg_of_t) {
  std::vector<Frame> frames;
  const int count = static_cast<int>(std::lround(duration_s * kFps));
  for (int i = 0; i < count; ++i) {
    const double t = start_s + i * kFramePeriodS;
    frames.push_back({t, alpha_deg_of_t(t)});
  }
  return frames;
}

/// Piecewise-linear bend 30° → 90° over [bend_start, bend_start + 0.35), hold 0.5 s, stretch
/// back over 0.35 s: the crossing times of any threshold are known exactly.
struct BendCycle {
  double bend_start_s;
  double rest_deg = 30.0;
  double bent_deg = 90.0;
  double ramp_s = 0.35;
  double hold_s = 0.5;

  double stretchStart() const { return bend_start_s + ramp_s + hold_s; }
  double alphaDeg(double t) const {
    const double span = bent_deg - rest_deg;
    if (t < bend_start_s) return rest_deg;
    if (t < bend_start_s + ramp_s) return rest_deg + span * (t - bend_start_s) / ramp_s;
    if (t < stretchStart()) return bent_deg;
    if (t < stretchStart() + ramp_s) return bent_deg - span * (t - stretchStart()) / ramp_s;
    return rest_deg;
  }
  double risingCrossing(double threshold_deg) const {
    return bend_start_s + ramp_s * (threshold_deg - rest_deg) / (bent_deg - rest_deg);
  }
  double fallingCrossing(double threshold_deg) const {
    return stretchStart() + ramp_s * (bent_deg - threshold_deg) / (bent_deg - rest_deg);
  }
};

TEST(GrabDetector, CleanCycleGivesOneGrabThenOneReleaseWithinDwellPlusOneFrame) {
  const GrabOptions options;
  // Several phases of the frame clock against the gesture, so the crossing falls anywhere in a
  // frame interval.
  for (const double phase : {0.0, 0.13, 0.37, 0.5, 0.81, 0.99}) {
    SCOPED_TRACE(phase);
    GrabDetector detector(options);
    const BendCycle cycle{0.5 + phase * kFramePeriodS};
    const auto recorded = run(detector, sample(0.0, 2.5, [&](double t) { return cycle.alphaDeg(t); }));
    const auto events = eventsOf(recorded);
    ASSERT_EQ(events.size(), 2u);
    EXPECT_EQ(events[0].type, GrabEventType::kGrab);
    EXPECT_EQ(events[1].type, GrabEventType::kRelease);

    const double crossings[2] = {cycle.risingCrossing(options.grab_threshold_deg),
                                 cycle.fallingCrossing(options.release_threshold_deg)};
    for (int i = 0; i < 2; ++i) {
      const double latency = toSeconds(events[i].t_ns) - crossings[i];
      EXPECT_GE(latency, options.min_dwell_s - 1e-9) << i;
      EXPECT_LE(latency, options.min_dwell_s + kFramePeriodS) << i;
      EXPECT_EQ(events[i].tip_position, tipFedAt(recorded, events[i].t_ns)) << i;
    }
    // The grabbing flag is the state between the two events, nowhere else.
    for (const Recorded& r : recorded) {
      const TimeNs t = toNs(r.frame.t_s);
      EXPECT_EQ(r.output.grabbing, t >= events[0].t_ns && t < events[1].t_ns) << r.frame.t_s;
    }
  }
}

TEST(GrabDetector, ExcursionShorterThanDwellFiresNothingLongerOneFires) {
  GrabOptions options;
  options.min_dwell_s = 0.02;
  // α at 60° for n frames between frames at 50°: the crossing of 55° is half a frame before the
  // first 60° frame, so n = 2 stays 12.5 ms past the threshold and n = 3 stays 20.8 ms.
  for (const int frames_past : {1, 2, 3, 4}) {
    SCOPED_TRACE(frames_past);
    GrabDetector detector(options);
    std::vector<Frame> frames;
    for (int i = 0; i < 20; ++i) {
      const bool past = i >= 10 && i < 10 + frames_past;
      frames.push_back({i * kFramePeriodS, past ? 60.0 : 50.0});
    }
    const auto events = eventsOf(run(detector, frames));
    const double stay_s = (frames_past - 0.5) * kFramePeriodS;
    EXPECT_EQ(events.size(), stay_s >= options.min_dwell_s ? 1u : 0u);
  }
}

TEST(GrabDetector, NoiseAroundTheGrabThresholdDoesNotChatter) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> noise(-3.0, 3.0);
  GrabDetector detector{GrabOptions{}};
  const auto recorded = run(detector, sample(0.0, 5.0, [&](double) { return 55.0 + noise(rng); }));
  const auto frames_above = std::count_if(recorded.begin(), recorded.end(), [](const Recorded& r) {
    return r.frame.alpha_deg >= GrabOptions{}.grab_threshold_deg;
  });
  ASSERT_GT(frames_above, 100);  // the noise really straddles the threshold
  const auto events = eventsOf(recorded);
  ASSERT_LE(events.size(), 1u);
  if (!events.empty()) { EXPECT_EQ(events[0].type, GrabEventType::kGrab); }
}

TEST(GrabDetector, NoiseAroundTheReleaseThresholdDoesNotChatter) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> noise(-3.0, 3.0);
  GrabDetector detector{GrabOptions{}};
  auto frames = sample(0.0, 0.2, [](double) { return 80.0; });
  const auto hover = sample(0.2, 5.0, [&](double) { return 40.0 + noise(rng); });
  frames.insert(frames.end(), hover.begin(), hover.end());
  const auto events = eventsOf(run(detector, frames));
  ASSERT_GE(events.size(), 1u);
  ASSERT_LE(events.size(), 2u);
  EXPECT_EQ(events[0].type, GrabEventType::kGrab);
  if (events.size() == 2) { EXPECT_EQ(events[1].type, GrabEventType::kRelease); }
}

TEST(GrabDetector, FlexionTenDegreesBelowTheGrabThresholdGivesNoEvent) {
  const GrabOptions options;
  const double max_deg = options.grab_threshold_deg - 10.0;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> noise(-1.0, 1.0);
  GrabDetector detector(options);
  // Cycles 20° → 44°, with noise, never above 45°.
  const auto recorded = run(detector, sample(0.0, 10.0, [&](double t) {
    return 32.0 + 12.0 * std::sin(2.0 * kPi * 0.4 * t) + noise(rng);
  }));
  for (const Recorded& r : recorded) {
    ASSERT_LE(r.frame.alpha_deg, max_deg);
    EXPECT_FALSE(r.output.grabbing);
    EXPECT_EQ(r.output.event.type, GrabEventType::kNone);
    EXPECT_LT(r.output.strength, 1.0);
  }
}

std::vector<Frame> invalidate(std::vector<Frame> frames, double from_s, double to_s) {
  for (Frame& f : frames) {
    if (f.t_s >= from_s && f.t_s < to_s) f.valid = false;
  }
  return frames;
}

TEST(GrabDetector, NoEventWhileLostAndAGrabIsResolvedWhenTrackingReturns) {
  const GrabOptions options;
  const BendCycle cycle{0.5};
  const auto clean = sample(0.0, 2.5, [&](double t) { return cycle.alphaDeg(t); });
  const double grab_crossing = cycle.risingCrossing(options.grab_threshold_deg);
  const double release_crossing = cycle.fallingCrossing(options.release_threshold_deg);

  // Lost across the grab crossing: nothing fires while lost; the grab fires a dwell after the
  // track returns (α is then well past the threshold).
  {
    GrabDetector detector(options);
    const double lost_from = grab_crossing - 0.05, lost_to = grab_crossing + 0.1;
    const auto recorded = run(detector, invalidate(clean, lost_from, lost_to));
    for (const Recorded& r : recorded) {
      if (!r.frame.valid) { EXPECT_EQ(r.output.event.type, GrabEventType::kNone); }
    }
    const auto events = eventsOf(recorded);
    ASSERT_EQ(events.size(), 2u);
    EXPECT_EQ(events[0].type, GrabEventType::kGrab);
    const double first_valid = std::ceil(lost_to * kFps) / kFps;
    EXPECT_GE(toSeconds(events[0].t_ns), first_valid + options.min_dwell_s - 1e-9);
    EXPECT_LE(toSeconds(events[0].t_ns), first_valid + options.min_dwell_s + kFramePeriodS);
  }
  // Lost while grabbing, across the stretch: the grab is held (no RELEASE while lost), then
  // released from the returning measurements, at the tip position of that frame.
  {
    GrabDetector detector(options);
    const double lost_from = cycle.stretchStart() - 0.05, lost_to = release_crossing + 0.2;
    const auto recorded = run(detector, invalidate(clean, lost_from, lost_to));
    for (const Recorded& r : recorded) {
      if (r.frame.valid) continue;
      EXPECT_TRUE(r.output.grabbing) << r.frame.t_s;
      EXPECT_EQ(r.output.event.type, GrabEventType::kNone) << r.frame.t_s;
    }
    const auto events = eventsOf(recorded);
    ASSERT_EQ(events.size(), 2u);
    EXPECT_EQ(events[1].type, GrabEventType::kRelease);
    EXPECT_GE(toSeconds(events[1].t_ns), lost_to + options.min_dwell_s - 1e-9);
    EXPECT_EQ(events[1].tip_position, tipFedAt(recorded, events[1].t_ns));
  }
  // Lost for the whole cycle: no event at all.
  {
    GrabDetector detector(options);
    const auto recorded = run(detector, invalidate(clean, 0.0, 10.0));
    EXPECT_TRUE(eventsOf(recorded).empty());
  }
}

TEST(GrabDetector, NonFiniteAlphaIsTreatedLikeALostTrack) {
  const GrabOptions options;
  const BendCycle cycle{0.5};
  auto frames = sample(0.0, 2.5, [&](double t) { return cycle.alphaDeg(t); });
  const double grab_crossing = cycle.risingCrossing(options.grab_threshold_deg);
  for (Frame& f : frames) {
    if (f.t_s >= grab_crossing - 0.05 && f.t_s < grab_crossing + 0.1) f.alpha_deg = std::nan("");
  }
  GrabDetector detector(options);
  const auto recorded = run(detector, frames);
  for (const Recorded& r : recorded) {
    EXPECT_TRUE(std::isfinite(r.output.strength));
    if (std::isnan(r.frame.alpha_deg)) {
      EXPECT_FALSE(r.output.grabbing);
      EXPECT_EQ(r.output.event.type, GrabEventType::kNone);
    }
  }
  const auto events = eventsOf(recorded);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_GE(toSeconds(events[0].t_ns), grab_crossing + 0.1 + options.min_dwell_s - 1e-9);
}

TEST(GrabDetector, ALostFrameRestartsTheDwell) {
  GrabOptions options;
  options.min_dwell_s = 0.05;  // six frames
  GrabDetector detector(options);
  std::vector<Frame> frames;
  for (int i = 0; i < 40; ++i) {
    // Past the threshold from frame 5 on, lost on frame 9 (before the dwell is over).
    frames.push_back({i * kFramePeriodS, i < 5 ? 50.0 : 70.0, i != 9});
  }
  const auto events = eventsOf(run(detector, frames));
  ASSERT_EQ(events.size(), 1u);
  EXPECT_GE(toSeconds(events[0].t_ns), 10 * kFramePeriodS + options.min_dwell_s - 1e-9);
}

TEST(GrabDetector, StrengthIsMonotonicInFlexionAndWithinZeroOne) {
  const GrabOptions options;
  double previous = -1.0;
  for (double alpha_deg = -30.0; alpha_deg <= 120.0; alpha_deg += 0.25) {
    const double s = grabStrength(options, degToRad(alpha_deg));
    EXPECT_GE(s, 0.0);
    EXPECT_LE(s, 1.0);
    EXPECT_GE(s, previous) << alpha_deg;
    previous = s;
    if (alpha_deg <= options.release_threshold_deg) { EXPECT_EQ(s, 0.0) << alpha_deg; }
    if (alpha_deg >= options.grab_threshold_deg) { EXPECT_EQ(s, 1.0) << alpha_deg; }
  }
  const double middle = 0.5 * (options.release_threshold_deg + options.grab_threshold_deg);
  EXPECT_NEAR(grabStrength(options, degToRad(middle)), 0.5, 1e-12);
  EXPECT_GT(grabStrength(options, degToRad(middle + 1.0)), grabStrength(options, degToRad(middle)));

  // The detector reports the same strength.
  GrabDetector detector(options);
  const auto out = detector.update(0, degToRad(47.0), tipAt(0.0), true);
  EXPECT_DOUBLE_EQ(out.strength, grabStrength(options, degToRad(47.0)));
}

TEST(GrabDetector, ResetDropsTheGrab) {
  GrabDetector detector{GrabOptions{}};
  const auto recorded = run(detector, sample(0.0, 0.2, [](double) { return 80.0; }));
  ASSERT_TRUE(recorded.back().output.grabbing);
  detector.reset();
  const auto out = detector.update(toNs(0.2), degToRad(80.0), tipAt(0.2), true);
  EXPECT_FALSE(out.grabbing);
  EXPECT_EQ(out.event.type, GrabEventType::kNone);
}

TEST(GrabOptions, ValidateNamesTheBadKeys) {
  EXPECT_TRUE(GrabOptions{}.validate().empty());

  auto keysOf = [](const GrabOptions& options) {
    std::vector<std::string> keys;
    for (const Violation& v : options.validate()) keys.push_back(v.key);
    return keys;
  };
  GrabOptions unordered;
  unordered.release_threshold_deg = 60.0;
  EXPECT_EQ(keysOf(unordered), std::vector<std::string>{"release_threshold_deg"});

  GrabOptions not_finite;
  not_finite.grab_threshold_deg = std::nan("");
  EXPECT_EQ(keysOf(not_finite), std::vector<std::string>{"grab_threshold_deg"});

  GrabOptions negative_dwell;
  negative_dwell.min_dwell_s = -0.01;
  EXPECT_EQ(keysOf(negative_dwell), std::vector<std::string>{"min_dwell_s"});

  try {
    GrabDetector detector(negative_dwell);
    FAIL() << "invalid options accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "GrabOptions");
    EXPECT_EQ(e.key(), "min_dwell_s");
  }
}

}  // namespace
}  // namespace fingertrack
