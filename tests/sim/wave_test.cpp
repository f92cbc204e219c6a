// The `wave` scenario: one reflective ball waved through the workspace, for the stereo
// self-calibration (docs/simulator.md, docs/calibration.md).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "fingertrack/sim/simulator.hpp"

namespace fingertrack::sim {
namespace {

RenderOptions cleanOptions() {
  RenderOptions o;
  o.noise_free = true;
  o.scene_max_dn = 0.0;
  o.scene_ambient_dn = 0.0;
  return o;
}

TEST(WaveScenario, LastsThirtySecondsAndTiltsCameraOneFifteenDegreesDown) {
  const ScenarioSpec spec = scenarioByName("wave");
  EXPECT_TRUE(spec.validate().empty());
  EXPECT_NEAR(spec.durationSeconds(), 30.0, 1e-9);
  const Rig plain = makeRig();
  const Simulator sim(plain, GloveModel{}, spec);
  EXPECT_TRUE(sim.rig().camera(0).T_world_cam.isApprox(plain.camera(0).T_world_cam, 1e-12));
  const Mat3 relative =
      plain.camera(1).T_world_cam.linear().transpose() * sim.rig().camera(1).T_world_cam.linear();
  const Eigen::AngleAxisd tilt(relative);
  EXPECT_NEAR(radToDeg(tilt.angle()), 15.0, 1e-9);
  EXPECT_NEAR(tilt.axis().x(), -1.0, 1e-9);
  EXPECT_TRUE(sim.rig().camera(1).T_world_cam.translation().isApprox(plain.camera(1).T_world_cam.translation()));
}

TEST(WaveScenario, DrawsOnlyTheOneBallWhoseTruthIsMarkerZero) {
  Simulator sim(makeRig(), GloveModel{}, scenarioByName("wave"), cleanOptions());
  std::vector<Image> images;
  FrameTruth truth;
  int frames_seen_by_both = 0, frames = 0;
  for (int i = 0; i < sim.frameCount(); i += 97, ++frames) {
    sim.render(i, images, truth);
    bool both = true;
    for (CameraIndex c = 0; c < 2; ++c) {
      const auto ci = static_cast<std::size_t>(c);
      for (int m = 1; m < kMarkerCount; ++m) EXPECT_TRUE(truth.occluded[ci][static_cast<std::size_t>(m)]);
      both = both && truth.visible[ci][0];
      // Every bright pixel belongs to the ball at marker 0's projection.
      const Vec2& p = truth.projected_px[ci][0];
      const double reach = truth.radius_px[ci][0] + 3.0;
      int bright = 0, stray = 0;
      for (int y = 0; y < images[ci].height_px; ++y)
        for (int x = 0; x < images[ci].width_px; ++x)
          if (images[ci].row(y)[x] > 100) {
            ++bright;
            stray += (Vec2(x, y) - p).norm() > reach ? 1 : 0;
          }
      EXPECT_EQ(stray, 0) << "frame " << i << " camera " << c;
      if (truth.visible[ci][0]) {
        EXPECT_GT(bright, 10) << "frame " << i << " camera " << c;
      }
    }
    frames_seen_by_both += both ? 1 : 0;
  }
  EXPECT_GE(frames_seen_by_both, 0.8 * frames);
}

TEST(WaveScenario, StaysInTheCommonViewAndCoversMostOfBothImagesAndADepthRange) {
  const Simulator sim(makeRig(), GloveModel{}, scenarioByName("wave"));
  constexpr int kCols = 8, kRows = 6;
  std::array<std::array<bool, kCols * kRows>, 2> covered{};
  double min_depth = 1e9, max_depth = 0.0;
  for (int i = 0; i < sim.frameCount(); i += 3) {
    const FrameTruth truth = sim.truth(i);
    for (CameraIndex c = 0; c < 2; ++c) {
      const auto ci = static_cast<std::size_t>(c);
      ASSERT_TRUE(truth.visible[ci][0]) << "frame " << i << " camera " << c;
      const Vec2& p = truth.projected_px[ci][0];
      const auto col = static_cast<int>(p.x() * kCols / sim.rig().camera(c).model.width());
      const auto row = static_cast<int>(p.y() * kRows / sim.rig().camera(c).model.height());
      covered[ci][static_cast<std::size_t>(row * kCols + col)] = true;
      const double depth = (sim.rig().camera(c).T_world_cam.inverse() * truth.markers[0]).z();
      min_depth = std::min(min_depth, depth);
      max_depth = std::max(max_depth, depth);
    }
  }
  for (const auto& cells : covered)
    EXPECT_GE(std::count(cells.begin(), cells.end(), true), kCols * kRows * 55 / 100);
  EXPECT_GT(max_depth - min_depth, 0.4);
}

}  // namespace
}  // namespace fingertrack::sim
