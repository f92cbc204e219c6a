#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "fingertrack/sim/motion.hpp"

namespace fingertrack::sim {
namespace {

Vec3 basePosition(const MotionScript& script, double t) {
  return script.sample(t).pose.T_world_base.translation();
}

TEST(Motion, SampleIsDeterministicAndDependsOnTheSeed) {
  ScenarioSpec spec = scenarioByName("slow");
  const MotionSample a = sampleMotion(spec, 3.21);
  const MotionSample b = sampleMotion(spec, 3.21);
  EXPECT_TRUE(a.pose.T_world_base.isApprox(b.pose.T_world_base, 0.0));
  EXPECT_EQ(a.pose.alpha, b.pose.alpha);
  spec.seed += 1;
  const MotionSample c = sampleMotion(spec, 3.21);
  EXPECT_GT((c.pose.T_world_base.translation() - a.pose.T_world_base.translation()).norm(), 1e-3);
}

TEST(Motion, StaticHandHasOnlyTremorOfTheRequestedSizeAndBand) {
  const ScenarioSpec spec = scenarioByName("static");
  const MotionScript script(spec);
  // Tremor is the deviation from the still pose; its RMS per axis is tremor_rms.
  const double dt = 0.001;
  double sum_sq = 0.0;
  int n = 0, zero_crossings = 0;
  double previous = 0.0;
  for (double t = 0.0; t < 10.0; t += dt, ++n) {
    const double dx = basePosition(script, t).x() - spec.hand_centre.x();
    sum_sq += dx * dx;
    if (n > 0 && (dx > 0) != (previous > 0)) ++zero_crossings;
    previous = dx;
  }
  EXPECT_NEAR(std::sqrt(sum_sq / n), spec.tremor_rms, 0.3 * spec.tremor_rms);
  // Two zero crossings per period: 8–12 Hz gives 160–240 crossings in 10 s.
  EXPECT_GE(zero_crossings, 140);
  EXPECT_LE(zero_crossings, 260);
  const MotionSample s = script.sample(1.0);
  EXPECT_NEAR(radToDeg(s.pose.alpha), 30.0, 1.0);
  EXPECT_NEAR(s.pose.beta, 2.0 / 3.0 * s.pose.alpha, 1e-12);
}

TEST(Motion, SlowDriftMovesAtAboutATenthOfAMetrePerSecond) {
  ScenarioSpec spec = scenarioByName("slow");
  spec.tremor_rms = 0.0;
  const MotionScript script(spec);
  double sum_sq = 0.0;
  int n = 0;
  const double dt = 0.01;
  for (double t = 0.0; t < spec.durationSeconds(); t += dt, ++n) {
    const double v = (basePosition(script, t + dt) - basePosition(script, t)).norm() / dt;
    sum_sq += v * v;
  }
  EXPECT_NEAR(std::sqrt(sum_sq / n), 0.1, 0.03);
}

TEST(Motion, FastSweepsReachButDoNotExceedTheirSpeedAndAccelerationLimits) {
  ScenarioSpec spec = scenarioByName("fast");
  spec.tremor_rms = 0.0;  // the limits are those of the script; tremor comes on top
  const MotionScript script(spec);
  const double dt = 0.002;
  double peak_speed = 0.0, peak_accel = 0.0;
  for (double t = dt; t < spec.durationSeconds(); t += dt) {
    const Vec3 a = basePosition(script, t - dt);
    const Vec3 b = basePosition(script, t);
    const Vec3 c = basePosition(script, t + dt);
    peak_speed = std::max(peak_speed, (c - a).norm() / (2 * dt));
    peak_accel = std::max(peak_accel, (c - 2 * b + a).norm() / (dt * dt));
  }
  EXPECT_GT(peak_speed, 1.4);
  EXPECT_LT(peak_speed, 1.55);
  EXPECT_GT(peak_accel, 12.0);
  EXPECT_LT(peak_accel, 20.5);
}

TEST(Motion, NoGrabKeepsAlphaTenDegreesBelowTheThresholdAndNeverGrabs) {
  const ScenarioSpec spec = scenarioByName("nograb");
  const MotionScript script(spec);
  double max_alpha = 0.0;
  for (int i = 0; i < spec.frames; ++i) {
    const MotionSample s = script.sample(i / spec.fps);
    max_alpha = std::max(max_alpha, s.pose.alpha);
    ASSERT_FALSE(s.grab) << "frame " << i;
  }
  EXPECT_LE(radToDeg(max_alpha), spec.grab_threshold_deg - 10.0);
  EXPECT_GT(radToDeg(max_alpha), 35.0) << "the finger must still fidget";
}

TEST(Motion, GrabTruthSpansFromBendStartToStretchEnd) {
  const ScenarioSpec spec = scenarioByName("grab");
  const MotionScript script(spec);
  ASSERT_GE(script.grabs().size(), 10u);
  const double threshold = degToRad(spec.grab_threshold_deg);
  for (const GrabInterval& g : script.grabs()) {
    if (g.end_s > spec.durationSeconds()) break;
    EXPECT_FALSE(script.sample(g.start_s - 1e-3).grab);
    EXPECT_TRUE(script.sample(g.start_s + 1e-3).grab);
    EXPECT_TRUE(script.sample(g.end_s - 1e-3).grab);
    EXPECT_FALSE(script.sample(g.end_s + 1e-3).grab);
    EXPECT_LT(script.sample(g.start_s).pose.alpha, threshold);
    EXPECT_LT(script.sample(g.end_s).pose.alpha, threshold);
    EXPECT_GT(radToDeg(script.sample(0.5 * (g.start_s + g.end_s)).pose.alpha), 85.0);
    const MotionSample mid = script.sample(0.5 * (g.start_s + g.end_s));
    EXPECT_NEAR(mid.pose.beta, spec.beta_ratio * mid.pose.alpha, 1e-12);
  }
}

TEST(Motion, OcclusionScenarioHasBothPaperPatternsAndMostlyVisibleFrames) {
  const ScenarioSpec spec = scenarioByName("occlusion");
  const MotionScript script(spec);
  int one_per_camera = 0, two_in_one = 0, all_shown = 0;
  for (int i = 0; i < spec.frames; ++i) {
    const double t = i / spec.fps;
    const auto h0 = script.hidden(0, t);
    const auto h1 = script.hidden(1, t);
    const auto n0 = std::count(h0.begin(), h0.end(), true);
    const auto n1 = std::count(h1.begin(), h1.end(), true);
    if (n0 == 0 && n1 == 0) {
      ++all_shown;
    } else if (n0 == 1 && n1 == 1) {
      ++one_per_camera;
      EXPECT_NE(std::find(h0.begin(), h0.end(), true) - h0.begin(),
                std::find(h1.begin(), h1.end(), true) - h1.begin())
          << "different markers must be lost in the two cameras, frame " << i;
    } else if ((n0 == 2 && n1 == 0) || (n0 == 0 && n1 == 2)) {
      ++two_in_one;
    } else {
      ADD_FAILURE() << "unexpected occlusion pattern at frame " << i;
    }
  }
  EXPECT_GT(one_per_camera, 200);
  EXPECT_GT(two_in_one, 200);
  EXPECT_GE(all_shown, spec.frames / 2);
}

TEST(Motion, ChessGrabsHappenWithTheFingertipOverTheSquares) {
  const ScenarioSpec spec = scenarioByName("chess");
  const MotionScript script(spec);
  const std::vector<ChessMove> moves = chessMoves(spec);
  const GloveModel glove;
  ASSERT_GE(script.grabs().size(), moves.size());
  for (size_t i = 0; i < moves.size(); ++i) {
    const GrabInterval& g = script.grabs()[i];
    // Fully bent, just after the bend: the tip is over the source square; just before the
    // stretch: over the target square.
    const double bend_end = g.start_s + spec.bend_duration_s + 0.05;
    const double stretch_start = g.end_s - spec.bend_duration_s - 0.01;
    const Vec3 tip_from = tipPose(glove, script.sample(bend_end).pose).translation();
    const Vec3 tip_to = tipPose(glove, script.sample(stretch_start).pose).translation();
    const Vec3 from = chessSquareCentre(moves[i].from);
    const Vec3 to = chessSquareCentre(moves[i].to);
    EXPECT_LT((tip_from - from).head<2>().norm(), 0.25 * kChessSquareSize) << moves[i].uci;
    EXPECT_LT((tip_to - to).head<2>().norm(), 0.25 * kChessSquareSize) << moves[i].uci;
  }
}

}  // namespace
}  // namespace fingertrack::sim
