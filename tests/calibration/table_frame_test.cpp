// The table frame from three resting-marker captures, against the simulated rig's table.
#include "fingertrack/calibration/table_frame.hpp"

#include <gtest/gtest.h>

#include "fingertrack/calibration/self_calibration.hpp"
#include "fingertrack/calibration/wave_simulation.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/sim_rig.hpp"

namespace fingertrack::calibration {
namespace {

constexpr double kBallRadius = 0.0045;

/// The marker resting at `spot` (world = table): 60 samples, 0.1 px noise, ±0.5 mm jitter.
std::vector<PointSample> resting(const Rig& truth, const Vec3& spot, std::uint64_t seed) {
  WaveOptions options;
  options.samples = 60;
  options.seed = seed;
  options.box_min = spot - Vec3::Constant(0.0005);
  options.box_max = spot + Vec3::Constant(0.0005);
  return simulateWave(truth, options).samples;
}

const Rig& truthRig() {
  static const Rig rig = tiltedCameraRig(sim::makeRig(), 1, -15.0);
  return rig;
}

std::array<Vec3, 3> spotsIn(const Rig& rig, const Rig& truth, const TableFrameOptions& options) {
  const double h = kBallRadius;
  const std::array<Vec3, 3> spots{Vec3(0, 0, h), Vec3(0.25, 0, h), Vec3(0, 0.2, h)};
  std::array<Vec3, 3> found;
  for (std::size_t k = 0; k < 3; ++k) found[k] = restingMarkerPosition(rig, resting(truth, spots[k], 10 + k), options, "spot");
  return found;
}

double angleDeg(const Mat3& a, const Mat3& b) { return radToDeg(Eigen::AngleAxisd(a.transpose() * b).angle()); }

TEST(TableFrame, TheTrueRigInCameraZeroFindsTheSimulatedTable) {
  const Rig& truth = truthRig();
  // What a fresh calibration knows: camera 0 at the origin.
  const Rig relative = withWorldFrame(truth, Pose3::Identity());
  EXPECT_TRUE(relative.camera(0).T_world_cam.isApprox(Pose3::Identity()));
  EXPECT_TRUE(relative.relativePose(0, 1).isApprox(truth.relativePose(0, 1), 1e-12));
  TableFrameOptions options;
  options.marker_height_m = kBallRadius;
  const auto spots = spotsIn(relative, truth, options);
  const Pose3 T_world_cam0 = tableFrame(relative, spots[0], spots[1], spots[2], options, "table");
  const Pose3& expected = truth.camera(0).T_world_cam;
  EXPECT_LT((T_world_cam0.translation() - expected.translation()).norm(), 0.001);
  EXPECT_LT(angleDeg(T_world_cam0.linear(), expected.linear()), 0.2);
  const Rig placed = withWorldFrame(relative, T_world_cam0);
  EXPECT_LT((placed.camera(1).T_world_cam.translation() - truth.camera(1).T_world_cam.translation()).norm(), 0.002);
}

TEST(TableFrame, AfterASelfCalibrationTheCamerasStandWhereTheSimulatedOnesDo) {
  const Rig& truth = truthRig();
  WaveOptions wave;
  wave.samples = 2000;
  SelfCalibrationOptions solver;
  solver.baseline_m = truth.relativePose(0, 1).translation().norm();
  const SelfCalibrationResult result = selfCalibrate(simulateWave(truth, wave).samples, solver);
  TableFrameOptions options;
  options.marker_height_m = kBallRadius;
  const auto spots = spotsIn(result.rig, truth, options);
  const Rig placed = withWorldFrame(result.rig, tableFrame(result.rig, spots[0], spots[1], spots[2], options, "table"));
  // Errors of the self-calibration's focal lengths (a few tenths of a per cent) carry over.
  for (CameraIndex c = 0; c < 2; ++c)
    EXPECT_LT((placed.camera(c).T_world_cam.translation() - truth.camera(c).T_world_cam.translation()).norm(), 0.02)
        << "camera " << c;
  EXPECT_LT(angleDeg(placed.camera(0).T_world_cam.linear(), truth.camera(0).T_world_cam.linear()), 1.0);
}

TEST(TableFrame, SwappedAxesCloseSpotsAndTooFewSamplesAreRefused) {
  const Rig relative = withWorldFrame(truthRig(), Pose3::Identity());
  TableFrameOptions options;
  const auto spots = spotsIn(relative, truthRig(), options);
  try {
    tableFrame(relative, spots[0], spots[2], spots[1], options, "table");
    FAIL() << "swapped axes accepted";
  } catch (const InputError& error) {
    EXPECT_NE(std::string(error.what()).find("swapped"), std::string::npos) << error.what();
  }
  EXPECT_THROW(tableFrame(relative, spots[0], spots[0] + Vec3(0.01, 0, 0), spots[2], options, "table"), InputError);
  EXPECT_THROW(tableFrame(relative, spots[0], spots[1], spots[0] + 0.5 * (spots[1] - spots[0]) + Vec3(0, 0, 0.01), options, "table"),
               InputError);
  const std::vector<PointSample> samples = resting(truthRig(), Vec3(0, 0, kBallRadius), 3);
  const std::span<const PointSample> few(samples.data(), 2);
  EXPECT_THROW(restingMarkerPosition(relative, few, options, "spot"), InputError);
}

}  // namespace
}  // namespace fingertrack::calibration
