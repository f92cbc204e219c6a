#include "fingertrack/calibration/self_calibration.hpp"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "../support/temp_dir.hpp"
#include "fingertrack/calibration/wave_simulation.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/sim_rig.hpp"

namespace fingertrack::calibration {
namespace {

// The simulated rig's optical axes meet at the workspace centre, which leaves the focal lengths
// undetermined (Newsam et al.); tilting camera 1 makes them skew and the capture informative.
constexpr double kTiltDeg = 20.0;

struct Errors {
  std::array<double, 2> focal_pct{0, 0};
  std::array<double, 2> principal_px{0, 0};
  double rotation_deg = 0;
  double direction_deg = 0;
  double baseline_m = 0;
  double point_rms_m = 0;
};

Errors compare(const Rig& truth, const SimulatedWave& wave, const SelfCalibrationResult& result) {
  Errors e;
  for (CameraIndex c = 0; c < 2; ++c) {
    const auto& t = truth.camera(c).model.intrinsics();
    const auto& s = result.rig.camera(c).model.intrinsics();
    e.focal_pct[static_cast<size_t>(c)] = 100.0 * std::abs(s.fx_px - t.fx_px) / t.fx_px;
    e.principal_px[static_cast<size_t>(c)] = Vec2(s.cx_px - t.cx_px, s.cy_px - t.cy_px).norm();
  }
  const Pose3 T_true = truth.relativePose(0, 1);
  const Pose3 T_solved = result.rig.relativePose(0, 1);
  e.rotation_deg = radToDeg(Eigen::AngleAxisd(T_true.linear().transpose() * T_solved.linear()).angle());
  const double cosine = T_true.translation().normalized().dot(T_solved.translation().normalized());
  e.direction_deg = radToDeg(std::acos(std::min(1.0, cosine)));
  e.baseline_m = T_solved.translation().norm() - T_true.translation().norm();
  const Pose3 T_cam0_world = truth.camera(0).T_world_cam.inverse();
  double sum = 0;
  int n = 0;
  for (size_t i = 0; i < wave.samples.size(); ++i) {
    if (!result.inlier[i] || wave.outlier[i]) continue;
    sum += (result.points_cam0[i] - T_cam0_world * wave.p_world[i]).squaredNorm();
    ++n;
  }
  e.point_rms_m = std::sqrt(sum / std::max(n, 1));
  return e;
}

SelfCalibrationOptions optionsFor(const Rig& truth) {
  SelfCalibrationOptions o;
  o.width_px = truth.camera(0).model.width();
  o.height_px = truth.camera(0).model.height();
  o.baseline_m = truth.relativePose(0, 1).translation().norm();
  return o;
}

void print(const Errors& e, const SelfCalibrationResult& result) {
  std::printf("focal error %.4f / %.4f %% (sigma %.3f / %.3f %%), principal %.3f / %.3f px, rotation %.4f deg, "
              "direction %.4f deg, points %.3f mm, rms %.3f / %.3f px, outliers %d\n",
              e.focal_pct[0], e.focal_pct[1], result.cameras[0].focal_sigma_pct, result.cameras[1].focal_sigma_pct,
              e.principal_px[0], e.principal_px[1], e.rotation_deg, e.direction_deg, 1e3 * e.point_rms_m,
              result.cameras[0].rms_px, result.cameras[1].rms_px, result.outliers);
}

/// One marker leaves the focal lengths weakly determined (docs/calibration.md): with 0.1 px noise
/// their sigma is 0.3-0.6 %, and rotation and 3-D points inherit that error. The reported
/// uncertainty must cover the actual error, and the rest must stay in proportion.
void expectWithinUncertainty(const Rig& truth, const SimulatedWave& wave, const SelfCalibrationResult& result) {
  const Errors e = compare(truth, wave, result);
  print(e, result);
  for (size_t c = 0; c < 2; ++c) {
    EXPECT_LT(e.focal_pct[c], 3.0 * result.cameras[c].focal_sigma_pct) << "camera " << c;
    EXPECT_LT(e.principal_px[c], 3.0 * result.cameras[c].principal_sigma_px.norm()) << "camera " << c;
    EXPECT_LE(result.cameras[c].rms_px, 0.15) << "camera " << c;
  }
  EXPECT_LT(e.rotation_deg, 0.5);
  EXPECT_LT(e.direction_deg, 0.3);
  EXPECT_NEAR(e.baseline_m, 0.0, 1e-9);
  EXPECT_LT(e.point_rms_m, 0.012);
}

/// A wave through the tilted rig, solved with the truth's baseline.
struct SolvedWave {
  Rig truth;
  SimulatedWave wave;
  SelfCalibrationResult result;
};

SolvedWave solveTiltedWave(const WaveOptions& wave_options) {
  SolvedWave solved{tiltedCameraRig(sim::makeRig(), 1, kTiltDeg), {}, {}};
  solved.wave = simulateWave(solved.truth, wave_options);
  solved.result = selfCalibrate(solved.wave.samples, optionsFor(solved.truth));
  return solved;
}

std::string refusalKey(std::span<const PointSample> samples, const SelfCalibrationOptions& options) {
  try {
    selfCalibrate(samples, options, "wave.csv");
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "wave.csv");
    EXPECT_EQ(std::string(error.what()).find('\n'), std::string::npos);
    return error.key();
  }
  return "accepted";
}

TEST(SelfCalibration, RecoversSkewedRigFromNoisyWave) {
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    WaveOptions wave_options;
    wave_options.seed = seed;
    const auto [truth, wave, result] = solveTiltedWave(wave_options);
    EXPECT_EQ(result.outliers, 0);
    EXPECT_TRUE(result.metric);
    expectWithinUncertainty(truth, wave, result);
  }
}

// Without noise and with the principal points where the prior expects them, the solver must
// land on the truth: this separates the model and the parametrisation from the weak focal
// observability of noisy captures.
TEST(SelfCalibration, NoiseFreeWaveGivesTheTruth) {
  sim::SimRigOptions rig_options;
  rig_options.principal_offset_x_px = 0.0;
  rig_options.principal_offset_y_px = 0.0;
  const Rig truth = tiltedCameraRig(sim::makeRig(rig_options), 1, kTiltDeg);
  WaveOptions wave_options;
  wave_options.noise_px = 0.0;
  const SimulatedWave wave = simulateWave(truth, wave_options);
  const SelfCalibrationResult result = selfCalibrate(wave.samples, optionsFor(truth));
  const Errors e = compare(truth, wave, result);
  print(e, result);
  for (size_t c = 0; c < 2; ++c) {
    EXPECT_LT(e.focal_pct[c], 0.01);
    EXPECT_LT(e.principal_px[c], 0.05);
    EXPECT_LT(result.cameras[c].rms_px, 1e-3);
    EXPECT_NEAR(result.cameras[c].k1, truth.camera(static_cast<CameraIndex>(c)).model.intrinsics().distortion[0], 1e-4);
  }
  EXPECT_LT(e.rotation_deg, 0.005);
  EXPECT_LT(e.direction_deg, 0.005);
  EXPECT_LT(e.point_rms_m, 1e-5);
}

TEST(SelfCalibration, GrossOutliersAreCountedAndDoNotMoveTheResult) {
  WaveOptions wave_options;
  wave_options.outlier_fraction = 0.05;
  const auto [truth, wave, result] = solveTiltedWave(wave_options);
  int true_outliers = 0, caught = 0;
  for (size_t i = 0; i < wave.samples.size(); ++i) {
    true_outliers += wave.outlier[i] ? 1 : 0;
    caught += (wave.outlier[i] && !result.inlier[i]) ? 1 : 0;
  }
  EXPECT_GT(true_outliers, 60);
  // A random pixel can land on the epipolar curve by chance: nearly all are caught, and few good
  // samples are lost.
  EXPECT_GE(caught, true_outliers * 95 / 100);
  EXPECT_LE(result.outliers, true_outliers + 10);
  expectWithinUncertainty(truth, wave, result);
}

TEST(SelfCalibration, ConvergesFromFocalGuesses30PercentOffWith20PercentOutliers) {
  const Rig truth = tiltedCameraRig(sim::makeRig(), 1, kTiltDeg);
  WaveOptions wave_options;
  wave_options.outlier_fraction = 0.2;
  const SimulatedWave wave = simulateWave(truth, wave_options);
  for (const double guess : {0.7, 1.3}) {
    SelfCalibrationOptions options = optionsFor(truth);
    options.focal_guess_px = guess * truth.camera(0).model.intrinsics().fx_px;
    const SelfCalibrationResult result = selfCalibrate(wave.samples, options);
    const int true_outliers = static_cast<int>(std::count(wave.outlier.begin(), wave.outlier.end(), true));
    EXPECT_NEAR(result.outliers, true_outliers, 0.05 * true_outliers);
    expectWithinUncertainty(truth, wave, result);
  }
}

TEST(SelfCalibration, WithoutMeasuredBaselineTheBaselineIsOne) {
  WaveOptions wave_options;
  wave_options.samples = 500;
  SolvedWave solved = solveTiltedWave(wave_options);
  SelfCalibrationOptions options = optionsFor(solved.truth);
  options.baseline_m = 0.0;
  const SelfCalibrationResult result = selfCalibrate(solved.wave.samples, options);
  EXPECT_FALSE(result.metric);
  EXPECT_NEAR(result.rig.relativePose(0, 1).translation().norm(), 1.0, 1e-9);
  EXPECT_NE(formatReport(result).find("unknown scale"), std::string::npos);
  // The same solution up to scale.
  const double baseline = solved.truth.relativePose(0, 1).translation().norm();
  EXPECT_LT((result.rig.relativePose(0, 1).translation() * baseline -
             solved.result.rig.relativePose(0, 1).translation()).norm(), 1e-6);
}

TEST(SelfCalibration, SolutionRoundTripsThroughTheCalibrationFile) {
  WaveOptions wave_options;
  wave_options.samples = 500;
  const SelfCalibrationResult result = solveTiltedWave(wave_options).result;
  const std::string path = (test::freshDir("self_calibration_file") / "calibration.yaml").string();
  saveStereoCalibration(path, result.rig);
  const Rig loaded = loadStereoCalibration(path);
  for (CameraIndex c = 0; c < 2; ++c) {
    EXPECT_LT((loaded.camera(c).model.intrinsics().K() - result.rig.camera(c).model.intrinsics().K()).norm(), 1e-9);
    for (size_t k = 0; k < 5; ++k)
      EXPECT_NEAR(loaded.camera(c).model.intrinsics().distortion[k], result.rig.camera(c).model.intrinsics().distortion[k], 1e-12);
  }
  EXPECT_LT((loaded.relativePose(0, 1).matrix() - result.rig.relativePose(0, 1).matrix()).norm(), 1e-9);
}

TEST(SelfCalibration, RefusesConvergingRigWhoseOpticalAxesMeet) {
  const Rig truth = sim::makeRig();
  const SimulatedWave wave = simulateWave(truth, WaveOptions{});
  EXPECT_NE(refusalKey(wave.samples, optionsFor(truth)).find("focal_sigma_pct"), std::string::npos);
}

TEST(SelfCalibration, RefusesSamplesNearOneDepthPlane) {
  const Rig truth = tiltedCameraRig(sim::makeRig(), 1, kTiltDeg);
  WaveOptions wave_options;
  wave_options.samples = 500;
  wave_options.box_min.z() = 0.15;
  wave_options.box_max.z() = 0.152;
  const SimulatedWave wave = simulateWave(truth, wave_options);
  const std::string key = refusalKey(wave.samples, optionsFor(truth));
  EXPECT_NE(key, "accepted");
  std::printf("planar capture refused with key '%s'\n", key.c_str());
}

TEST(SelfCalibration, RefusesTooFewSamples) {
  const Rig truth = tiltedCameraRig(sim::makeRig(), 1, kTiltDeg);
  WaveOptions wave_options;
  wave_options.samples = 50;
  const SimulatedWave wave = simulateWave(truth, wave_options);
  EXPECT_EQ(refusalKey(wave.samples, optionsFor(truth)), "samples");
}

TEST(SelfCalibration, RejectsPixelsOutsideTheImage) {
  const Rig truth = tiltedCameraRig(sim::makeRig(), 1, kTiltDeg);
  WaveOptions wave_options;
  wave_options.samples = 200;
  const SimulatedWave wave = simulateWave(truth, wave_options);
  SelfCalibrationOptions options = optionsFor(truth);
  options.width_px = 640;  // the wrong --image-size
  EXPECT_EQ(refusalKey(wave.samples, options).substr(0, 7), "sample ");
}

}  // namespace
}  // namespace fingertrack::calibration
