// The issue-5 goals on simulated captures (docs/calibration.md, "Measured"): known distances of the
// glove or a wand determine the focal lengths that a waved marker leaves free on converging rigs.
#include <cmath>

#include <gtest/gtest.h>

#include "fingertrack/calibration/calibration_scenario.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/sim_rig.hpp"

namespace fingertrack::calibration {
namespace {

void print(const CalibrationMetrics& m) {
  std::printf("samples %d outliers %d/%d ball frames %d | rms %.4f px ratio %.4f | focal err %.4f %% sigma %.4f %% | "
              "principal %.3f px | rot %.4f deg | dir %.4f deg | baseline tape %.4f %% distances %.4f %% | "
              "tri %.3f/%.3f mm ratio %.3f (tape %.3f, unaligned %.3f) | %.2f s\n",
              m.samples, m.outliers, m.true_outliers, m.ball_frames_used, m.reprojection_rmse_px, m.reprojection_ratio,
              m.focal_error_pct, m.focal_sigma_pct, m.principal_error_px, m.rotation_error_deg,
              m.translation_direction_error_deg, m.baseline_error_pct_tape, m.baseline_error_pct_distances,
              1e3 * m.triangulation_rmse_m, 1e3 * m.true_triangulation_rmse_m, m.triangulation_ratio,
              m.triangulation_ratio_tape, m.triangulation_ratio_unaligned, m.seconds);
  std::printf("%s", formatReport(m.result).c_str());
}

/// The goals of issue 5 (the benchmark reports the same figures).
void expectGoals(const CalibrationMetrics& m) {
  print(m);
  EXPECT_LE(m.reprojection_ratio, 1.05);
  EXPECT_LE(m.focal_error_pct, 0.5);
  EXPECT_LE(m.rotation_error_deg, 0.05);
  EXPECT_LE(m.translation_direction_error_deg, 0.1);
  EXPECT_LE(m.baseline_error_pct_tape, 0.2);
  EXPECT_LE(m.baseline_error_pct_distances, 0.2);
  EXPECT_LE(m.triangulation_ratio, 1.2);
  // The reported uncertainty covers the actual error.
  EXPECT_LE(m.focal_error_pct, 3.0 * m.focal_sigma_pct);
}

/// Half the benchmark's wave and glove capture (fingertrack-bench calibration), glove and wand.
CalibrationScenario shortScenario() {
  CalibrationScenario s;
  s.wave.samples = 1500;
  s.glove_capture.frames = 300;
  s.wand = true;
  s.wand_capture.frames = 200;
  return s;
}

TEST(KnownDistances, ConvergingRigWithGloveAndWandMeetsTheGoals) { expectGoals(runCalibrationScenario(shortScenario())); }

TEST(KnownDistances, NearParallelRigWithGloveAndWandMeetsTheGoals) {
  CalibrationScenario s = shortScenario();
  s.name = "near_parallel";
  s.rig.near_parallel = true;
  expectGoals(runCalibrationScenario(s));
}

TEST(KnownDistances, ConvergingRigWithWandAloneMeetsTheGoals) {
  CalibrationScenario s = shortScenario();
  s.glove = false;
  expectGoals(runCalibrationScenario(s));
}

// The glove alone (no prop): its links of 20-44 mm pin the focal lengths and the scale well, but
// the principal points, and with them the rotation, only to about 1 px and 0.05-0.1 degrees
// (docs/calibration.md): the reported uncertainties must cover the errors.
TEST(KnownDistances, ConvergingRigWithGloveAloneFixesFocalLengthsAndScale) {
  for (std::uint64_t seed = 1; seed <= 2; ++seed) {
    CalibrationScenario s = shortScenario();
    s.wand = false;
    s.wave.seed = seed;
    s.glove_capture.seed = seed + 10;
    const CalibrationMetrics m = runCalibrationScenario(s);
    print(m);
    EXPECT_LE(m.reprojection_ratio, 1.05);
    EXPECT_LE(m.focal_error_pct, 0.5);
    EXPECT_LE(m.focal_error_pct, 3.0 * m.focal_sigma_pct);
    EXPECT_LE(m.baseline_error_pct_distances, 0.2);
    EXPECT_LE(m.baseline_error_pct_distances, 300.0 * m.result.distance_baseline_sigma_m / m.result.distance_baseline_m);
    EXPECT_LE(m.rotation_error_deg, 3.0 * m.result.rotation_sigma_deg);
    EXPECT_LE(m.translation_direction_error_deg, 3.0 * m.result.translation_direction_sigma_deg);
    EXPECT_LE(m.rotation_error_deg, 0.2);
  }
}

}  // namespace
}  // namespace fingertrack::calibration

namespace fingertrack::calibration {
namespace {

TEST(KnownDistances, ConvergesFromFocalGuesses30PercentOffWith20PercentOutliers) {
  for (const double guess : {0.7, 1.3}) {
    CalibrationScenario s = shortScenario();
    s.focal_guess_factor = guess;
    s.wave.outlier_fraction = 0.2;
    s.glove_capture.outlier_fraction = 0.2;
    const CalibrationMetrics m = runCalibrationScenario(s);
    EXPECT_NEAR(m.outliers, m.true_outliers, 0.05 * m.true_outliers) << "guess " << guess;
    expectGoals(m);
  }
}

TEST(KnownDistances, IdentifiesShuffledGloveBallsWithoutMistakes) {
  const Rig truth = sim::makeRig();
  BallCaptureOptions options;
  options.frames = 300;
  options.outlier_fraction = 0.1;
  const SimulatedBallCapture sim = simulateGloveCapture(truth, GloveModel{}, options);
  IdentificationCounts counts;
  const std::vector<IdentifiedFrame> frames = identifyBalls(truth, sim.capture, {}, &counts);
  EXPECT_EQ(counts.frames, 300);
  EXPECT_EQ(counts.identified, static_cast<int>(frames.size()));
  EXPECT_EQ(counts.identified + counts.wrong_blob_count + counts.unpaired + counts.ambiguous + counts.mismatched, 300);
  EXPECT_GE(counts.identified, 220);
  int outliers_kept = 0;
  for (const IdentifiedFrame& frame : frames) {
    if (sim.outlier[static_cast<size_t>(frame.frame)]) {
      ++outliers_kept;
      continue;
    }
    for (size_t ball = 0; ball < kMarkerCount; ++ball) {
      const Vec3& p = sim.balls_world[static_cast<size_t>(frame.frame)][ball];
      EXPECT_LT((frame.point_world[ball] - p).norm(), 0.001) << "frame " << frame.frame << " ball " << ball;
      for (CameraIndex c = 0; c < 2; ++c)
        EXPECT_LT((frame.pixel[ball][static_cast<size_t>(c)] - *truth.project(c, p)).norm(), 1.0);
    }
  }
  // A random pixel near the right epipolar line can pass; it then breaks the distances.
  EXPECT_LE(outliers_kept, 3);
}

std::string refusalKey(const CalibrationScenario& s, std::span<const PointSample> samples,
                       std::span<const BallCapture> captures) {
  const Rig truth = sim::makeRig(s.rig);
  SelfCalibrationOptions options;
  options.width_px = truth.camera(0).model.width();
  options.height_px = truth.camera(0).model.height();
  try {
    selfCalibrate(samples, options, "wave.csv", captures);
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "wave.csv");
    EXPECT_EQ(std::string(error.what()).find('\n'), std::string::npos);
    std::printf("refused: %s\n", error.what());
    return error.key();
  }
  return "accepted";
}

struct Captures {
  SimulatedWave wave;
  std::vector<BallCapture> balls;
};

Captures simulate(const CalibrationScenario& s) {
  const Rig truth = sim::makeRig(s.rig);
  return {simulateWave(truth, s.wave), {simulateGloveCapture(truth, s.glove_model, s.glove_capture).capture}};
}

TEST(KnownDistances, RefusesWaveAlongALine) {
  CalibrationScenario s = shortScenario();
  s.wave.samples = 500;
  s.wave.box_min = Vec3(-0.3, -0.001, 0.149);
  s.wave.box_max = Vec3(0.3, 0.001, 0.151);
  Captures c = simulate(s);
  EXPECT_EQ(refusalKey(s, c.wave.samples, c.balls).substr(0, 8), "camera 0");
}

TEST(KnownDistances, RefusesCameraThatSeesOnlyOnePlace) {
  CalibrationScenario s = shortScenario();
  s.wave.samples = 500;
  Captures c = simulate(s);
  for (PointSample& sample : c.wave.samples) sample.pixel[1] = Vec2(400.0, 300.0);
  EXPECT_EQ(refusalKey(s, c.wave.samples, c.balls), "camera 1 spread_px");
}

TEST(KnownDistances, RefusesGloveCaptureOneCameraDoesNotSee) {
  CalibrationScenario s = shortScenario();
  s.wave.samples = 500;
  Captures c = simulate(s);
  for (BlobFrame& frame : c.balls[0].frames) frame.blobs[1].clear();
  EXPECT_EQ(refusalKey(s, c.wave.samples, c.balls), "glove camera 1");
}

TEST(KnownDistances, RefusesGloveCaptureWithTooFewIdentifiableFrames) {
  CalibrationScenario s = shortScenario();
  s.wave.samples = 500;
  Captures c = simulate(s);
  // A stray reflection in every frame but a few: five blobs where four balls are expected.
  for (size_t f = 5; f < c.balls[0].frames.size(); ++f) c.balls[0].frames[f].blobs[0].push_back(Vec2(100.0, 100.0));
  EXPECT_EQ(refusalKey(s, c.wave.samples, c.balls), "glove frames");
}

TEST(KnownDistances, RefusesConvergingRigWithoutKnownDistances) {
  CalibrationScenario s = shortScenario();
  Captures c = simulate(s);
  EXPECT_NE(refusalKey(s, c.wave.samples, {}).find("focal_sigma_pct"), std::string::npos);
}

TEST(KnownDistances, RefusesTooFewSamples) {
  CalibrationScenario s = shortScenario();
  s.wave.samples = 60;
  Captures c = simulate(s);
  EXPECT_EQ(refusalKey(s, c.wave.samples, c.balls), "samples");
}

}  // namespace
}  // namespace fingertrack::calibration
