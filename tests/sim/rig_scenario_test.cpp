#include <gtest/gtest.h>

#include <cmath>
#include <utility>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/simulator.hpp"

namespace fingertrack::sim {
namespace {

Vec3 opticalAxis(const Rig& rig, int camera) {
  return rig.camera(camera).T_world_cam.linear().col(2);
}

TEST(SimRig, ConvergingCamerasLookDownAtTheWorkspaceFromOneMetre) {
  const SimRigOptions options;
  const Rig rig = makeRig(options);
  ASSERT_EQ(rig.cameraCount(), 2);
  EXPECT_TRUE(validateStereoRig(rig).empty());
  for (int c = 0; c < 2; ++c) {
    const Vec3 centre = rig.camera(c).T_world_cam.translation();
    EXPECT_NEAR((centre - options.workspace_centre).norm(), options.camera_distance, 1e-9);
    EXPECT_LT(opticalAxis(rig, c).z(), -0.5) << "camera " << c << " must look down";
    const auto px = rig.project(c, options.workspace_centre);
    ASSERT_TRUE(px);
    EXPECT_NEAR(px->x(), 639.5, 10.0);
    EXPECT_NEAR(px->y(), 511.5, 10.0);
  }
  const double angle = radToDeg(std::acos(opticalAxis(rig, 0).dot(opticalAxis(rig, 1))));
  EXPECT_NEAR(angle, options.separation_deg, 1e-6);
  EXPECT_NEAR(rig.camera(0).model.intrinsics().fx_px, 640.0 / std::tan(degToRad(30.0)), 1e-9);
}

TEST(SimRig, NearParallelCamerasAreABaselineApartWithAlmostParallelAxes) {
  SimRigOptions options;
  options.near_parallel = true;
  const Rig rig = makeRig(options);
  const Vec3 baseline = rig.camera(1).T_world_cam.translation() - rig.camera(0).T_world_cam.translation();
  EXPECT_NEAR(baseline.norm(), 0.3, 1e-9);
  const double angle = radToDeg(std::acos(opticalAxis(rig, 0).dot(opticalAxis(rig, 1))));
  EXPECT_NEAR(angle, 2.0 * options.near_parallel_toe_in_deg, 1e-6);
  EXPECT_TRUE(validateStereoRig(rig).empty());
}

TEST(SimRig, RejectsUnreachableSeparation) {
  SimRigOptions options;
  options.elevation_deg = 60.0;
  options.separation_deg = 75.0;  // two axes at 60° elevation are at most 60° apart
  EXPECT_FALSE(options.validate().empty());
  EXPECT_THROW(makeRig(options), InputError);
}

TEST(Scenarios, EveryNamedScenarioIsValidAndStatesRateAndExposure) {
  for (const std::string& name : scenarioNames()) {
    const ScenarioSpec spec = scenarioByName(name);
    EXPECT_EQ(spec.name, name);
    EXPECT_TRUE(spec.validate().empty()) << name;
    EXPECT_DOUBLE_EQ(spec.fps, 120.0);
    EXPECT_NEAR(spec.exposure_s, 0.001, 1e-12);
    // The wave is a 30 s calibration capture, not a tracking run.
    if (name != "wave") {
      EXPECT_GE(spec.frames, 5000);
    }
  }
}

TEST(Scenarios, UnknownNameIsAnInputErrorNamingIt) {
  try {
    scenarioByName("sideways");
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_EQ(e.value(), "sideways");
    EXPECT_NE(e.rule().find("static"), std::string::npos);
  }
}

TEST(Scenarios, ValidateRejectsExposureLongerThanTheFrame) {
  ScenarioSpec spec = scenarioByName("static");
  spec.exposure_s = 0.01;
  const Violations v = spec.validate();
  ASSERT_FALSE(v.empty());
  EXPECT_EQ(v.front().key, "exposure_s");
}

TEST(Scenarios, ClutterScenariosHaveTheirCountOfSpuriousBlobsPerImage) {
  for (const auto& [name, count] : {std::pair{"clutter20", 20}, std::pair{"clutter50", 50}}) {
    const ScenarioSpec spec = scenarioByName(name);
    EXPECT_EQ(spec.static_reflections + spec.glints_per_image, count) << name;
    EXPECT_GT(spec.static_reflections, 0) << name;
    EXPECT_GT(spec.glints_per_image, 0) << name;
    EXPECT_EQ(spec.motion, MotionKind::kDrift) << name;
  }
}

TEST(Chess, SquaresAndMovesFollowTheBoardGeometry) {
  const Vec3 a1 = chessSquareCentre(parseChessSquare("a1"));
  const Vec3 h8 = chessSquareCentre(parseChessSquare("h8"));
  EXPECT_NEAR(a1.x(), -3.5 * kChessSquareSize, 1e-12);
  EXPECT_NEAR(a1.y(), -3.5 * kChessSquareSize, 1e-12);
  EXPECT_NEAR((a1 + h8).norm(), 0.0, 1e-12) << "board centred at the origin";
  const std::vector<ChessMove> moves = chessMoves(scenarioByName("chess"));
  ASSERT_FALSE(moves.empty());
  EXPECT_EQ(moves.front().uci, "e2e4");
  EXPECT_EQ(moves.front().from.file, 4);
  EXPECT_EQ(moves.front().to.rank, 3);
  EXPECT_THROW(parseChessSquare("i9"), InputError);
  ScenarioSpec bad = scenarioByName("chess");
  bad.chess_moves = {"e2e2"};
  EXPECT_THROW(chessMoves(bad), InputError);
}

}  // namespace
}  // namespace fingertrack::sim
