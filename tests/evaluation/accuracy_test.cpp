// Issue 2's accuracy goals on shortened runs of the benchmark's own scenarios: the same code
// fingertrack-bench runs, on fewer frames so the suite stays quick.
#include "fingertrack/evaluation/accuracy.hpp"

#include <gtest/gtest.h>

namespace fingertrack::evaluation {
namespace {

constexpr int kFrames = 700;

AccuracyRun shortRun(const std::string& name) {
  for (AccuracyRun run : defaultAccuracyRuns()) {
    if (run.name == name) {
      run.frames = kFrames;
      return run;
    }
  }
  ADD_FAILURE() << "no benchmark run named " << name;
  return {};
}

class Accuracy : public ::testing::TestWithParam<std::string> {};

TEST_P(Accuracy, ChainIdentifiedWithoutSwapsAndCentroidsAccurate) {
  const AccuracyResult r = runAccuracy(shortRun(GetParam()));
  ASSERT_GT(r.eligible_frames, kFrames / 4) << "scenario hardly ever shows all four markers";
  EXPECT_GE(r.full_chain_fraction, 0.999);
  EXPECT_EQ(r.identity_swaps, 0);
  EXPECT_LE(r.centroid_rmse_px, 0.1);
  EXPECT_GT(r.centroid_samples, r.eligible_frames * 8 - 1);
}

INSTANTIATE_TEST_SUITE_P(Scenarios, Accuracy,
                         ::testing::Values("static", "slow", "fast", "clutter20", "clutter50",
                                           "occlusion", "slow_glove_error",
                                           "slow_calibration_error"));

// Issue 7: among 50 reflections per image, some merging with markers, the chain is identified
// with the filter's prior in ≥ 99 % of the frames, merged ones included, with no identity swap.
TEST(Accuracy, Clutter50ChainIdentifiedWithThePriorEvenWhereGlintsMergeWithMarkers) {
  const AccuracyResult r = runAccuracy(shortRun("clutter50"));
  ASSERT_GT(r.merged_frames, kFrames / 20) << "clutter50 must merge reflections with markers";
  EXPECT_GE(r.prior_full_chain_fraction, 0.99);
  EXPECT_GE(r.prior_merged_full_chain_fraction, 0.99);
  EXPECT_EQ(r.prior_identity_swaps, 0);
  EXPECT_EQ(r.identity_swaps, 0);
}

TEST(Accuracy, RawMarkersWithinAThirdOfAMillimetreWhenSlow) {
  for (const char* name : {"static", "slow"}) {
    const AccuracyResult r = runAccuracy(shortRun(name));
    EXPECT_LE(r.marker_rmse_mm, 0.3) << name;
    EXPECT_GT(r.marker_samples, 4L * r.eligible_frames - 1) << name;
  }
}

TEST(Accuracy, JsonHasTheKeysOfIssue2) {
  AccuracyResult r;
  r.name = "static";
  const std::string json = accuracyJson({r}, "test machine");
  for (const char* key : {"\"scenarios\"", "\"static\"", "\"frames\"", "\"centroid_rmse_px\"",
                          "\"marker_rmse_mm\"", "\"full_chain_fraction\"", "\"identity_swaps\"",
                          "\"prior_full_chain_fraction\"", "\"prior_identity_swaps\"",
                          "\"merged_frames\"", "\"prior_merged_full_chain_fraction\"",
                          "\"segment_p50_us\"", "\"segment_p99_us\"", "\"match_p50_us\"",
                          "\"match_p99_us\""}) {
    EXPECT_NE(json.find(key), std::string::npos) << key;
  }
}

}  // namespace
}  // namespace fingertrack::evaluation

namespace fingertrack::evaluation {
namespace {

// Issue 3's goals for the tracker, on shortened runs of the benchmark's scenarios.
AccuracyResult trackedRun(const std::string& name, int frames) {
  AccuracyRun run = shortRun(name);
  run.frames = frames;
  return runAccuracy(run);
}

TEST(Tracking, FilterBeatsRawMarkersAndMeetsTheAccuracyGoals) {
  for (const char* name :
       {"static", "slow", "fast", "clutter20", "clutter50", "occlusion", "grab", "nograb", "chess"}) {
    const AccuracyResult r = trackedRun(name, 900);
    EXPECT_LE(r.tip_rmse_mm, r.raw_tip_rmse_mm) << name;
    EXPECT_LE(r.pointing_rmse_deg, 0.5) << name;
    EXPECT_LE(r.roll_rmse_deg, 1.0) << name;
    EXPECT_LE(r.alpha_rmse_deg, 0.5) << name;
    EXPECT_LE(r.beta_rmse_deg, 0.5) << name;
    EXPECT_GT(r.tip_samples, 800) << name;
    const std::string scenario = name;
    const double tip_goal_mm = scenario == "static" || scenario == "slow" ? 0.3 : 1.0;
    if (scenario == "static" || scenario == "slow" || scenario == "fast") {
      EXPECT_LE(r.tip_rmse_mm, tip_goal_mm) << name;
    }
  }
}

TEST(Tracking, OcclusionPatternsAreTrackedThroughout) {
  const AccuracyResult occlusion = trackedRun("occlusion", 1200);
  const AccuracyResult slow = trackedRun("slow", 1200);
  EXPECT_EQ(occlusion.tracked_fraction, 1.0);
  EXPECT_LE(occlusion.tip_rmse_mm, 2.0 * slow.tip_rmse_mm);
}

TEST(Tracking, PublishedCovarianceTellsTheTruthInSlow) {
  // Fewer runs than the benchmark's 50 (wider band), on the benchmark's seeds.
  const AccuracyResult nees = runNees("slow", 20, 300);
  EXPECT_GT(nees.nees_pos_mean, nees.nees_band_low);
  EXPECT_LT(nees.nees_pos_mean, nees.nees_band_high);
  EXPECT_GT(nees.nees_rot_mean, nees.nees_band_low);
  EXPECT_LT(nees.nees_rot_mean, nees.nees_band_high);
}

TEST(Tracking, GrabsDetectedWithoutFalseEventsAndQuickly) {
  const AccuracyResult grab = trackedRun("grab", 1500);
  ASSERT_GE(grab.true_grabs, 3);
  EXPECT_EQ(grab.grab_precision, 1.0);
  EXPECT_EQ(grab.grab_recall, 1.0);
  EXPECT_LE(grab.grab_latency_frames, 2.0);
  EXPECT_EQ(trackedRun("nograb", 1500).grab_events, 0);
}

}  // namespace
}  // namespace fingertrack::evaluation
