// Live wand capture: the simulated wave through the daemon's sim source, and synthetic images
// for the one-blob rule and the static mask.
#include "fingertrack/calibration/capture.hpp"

#include <cmath>

#include <gtest/gtest.h>

#include "fingertrack/calibration/self_calibration.hpp"
#include "fingertrack/sim/simulator.hpp"
#include "fingertrack/sources/sim_source.hpp"

namespace fingertrack::calibration {
namespace {

SimSourceOptions waveSource(std::int64_t frames) {
  SimSourceOptions options;
  options.scenario = "wave";
  options.rate = 0.0;  // the source's own clock, as fast as it renders
  options.max_frames = frames;
  return options;
}

TEST(WaveCapture, KeepsTheSimulatedBallAtItsTrueProjectionAndCountsEverySet) {
  SimSource source(waveSource(400));
  source.start();
  WaveCaptureOptions options;
  options.target_samples = 10000;
  WaveCapture capture(0, 0, options);
  std::atomic<bool> stop{false};
  int calls = 0;
  const CaptureEnd end = runCapture(source, capture, stop, [&](const WaveCapture&, TimeNs, std::span<const std::int64_t>) { ++calls; });
  source.stop();
  EXPECT_EQ(end, CaptureEnd::kEndOfData);
  const CaptureCounts& n = capture.counts();
  EXPECT_EQ(n.sets, 400);
  EXPECT_EQ(calls, 400);
  // One second of mask learning at 120 fps, then every set is kept or counted as skipped.
  EXPECT_NEAR(static_cast<double>(n.learning), 120.0, 1.0);
  EXPECT_EQ(n.kept + n.no_blob + n.several_blobs + n.learning, n.sets);
  EXPECT_GT(n.kept, 250);
  EXPECT_EQ(capture.widthPx(), 1280);
  EXPECT_EQ(capture.mask().size(), 0u);

  const sim::Simulator& sim = source.simulator();
  double worst = 0.0;
  for (const PointSample& sample : capture.samples()) {
    const auto frame = static_cast<int>(std::lround(static_cast<double>(sample.t_ns) * sim.spec().fps * 1e-9));
    const sim::FrameTruth truth = sim.truth(frame);
    for (std::size_t c = 0; c < 2; ++c) worst = std::max(worst, (sample.pixel[c] - truth.projected_px[c][0]).norm());
  }
  EXPECT_LT(worst, 0.5);
  EXPECT_GT(capture.coverage(0).coveredFraction(), 0.05);
}

TEST(WaveCapture, StopsAtTheTargetAndAtTheTimeLimit) {
  std::atomic<bool> stop{false};
  {
    SimSource source(waveSource(0));
    source.start();
    WaveCaptureOptions options;
    options.target_samples = 50;
    WaveCapture capture(0, 0, options);
    EXPECT_EQ(runCapture(source, capture, stop, {}), CaptureEnd::kTarget);
    EXPECT_EQ(capture.samples().size(), 50u);
  }
  {
    SimSource source(waveSource(0));
    source.start();
    WaveCaptureOptions options;
    options.max_seconds = 2.0;
    WaveCapture capture(0, 0, options);
    EXPECT_EQ(runCapture(source, capture, stop, {}), CaptureEnd::kTimeUp);
    EXPECT_NEAR(capture.elapsedSeconds(), 2.0, 0.01);
  }
  {
    SimSource source(waveSource(0));
    source.start();
    WaveCapture capture(0, 0);
    std::atomic<bool> stopped{true};
    EXPECT_EQ(runCapture(source, capture, stopped, {}), CaptureEnd::kStopped);
    EXPECT_EQ(capture.counts().sets, 0);
  }
}

/// Two black images with bright discs at the given centres.
std::array<Image, 2> discs(const std::array<std::vector<Vec2>, 2>& centres) {
  std::array<Image, 2> images{Image(320, 240), Image(320, 240)};
  for (std::size_t c = 0; c < 2; ++c)
    for (const Vec2& centre : centres[c])
      for (int y = 0; y < 240; ++y)
        for (int x = 0; x < 320; ++x)
          if ((Vec2(x, y) - centre).norm() <= 3.0) images[c].row(y)[x] = 250;
  return images;
}

TEST(WaveCapture, MasksAStaticReflectionLearntFirstAndSkipsSetsWithoutExactlyOneBlobPerCamera) {
  const Vec2 glint(40.0, 40.0);
  for (bool learn : {true, false}) {
    WaveCaptureOptions options;
    options.learn_mask = learn;
    WaveCapture capture(320, 240, options);
    TimeNs t = 0;
    const TimeNs period = 10'000'000;
    // 1.2 s with only the reflection in view, then the marker moves.
    for (; t < 1'200'000'000; t += period) {
      const auto images = discs({{{glint}, {glint}}});
      const std::array<ImageView, 2> views{images[0].view(), images[1].view()};
      capture.addImages(t, views);
    }
    for (int i = 0; i < 50; ++i, t += period) {
      const Vec2 marker(100.0 + 3.0 * i, 120.0 + 0.5 * i);
      const auto images = discs({{{glint, marker}, {glint, marker + Vec2(5, 0)}}});
      const std::array<ImageView, 2> views{images[0].view(), images[1].view()};
      const bool kept = capture.addImages(t, views);
      if (learn) {
        EXPECT_TRUE(kept);
        EXPECT_NEAR((capture.samples().back().pixel[0] - marker).norm(), 0.0, 0.05);
        EXPECT_NEAR((capture.samples().back().pixel[1] - marker - Vec2(5, 0)).norm(), 0.0, 0.05);
      } else {
        EXPECT_FALSE(kept);
      }
    }
    // Nothing in camera 1: no blob.
    const auto images = discs({{{Vec2(200, 100)}, {}}});
    const std::array<ImageView, 2> views{images[0].view(), images[1].view()};
    EXPECT_FALSE(capture.addImages(t, views));
    const CaptureCounts& n = capture.counts();
    if (learn) {
      EXPECT_EQ(capture.mask().size(), 2u);
      EXPECT_EQ(n.kept, 50);
      EXPECT_EQ(n.several_blobs, 0);
      EXPECT_GE(n.masked_blobs, 100);
      // The reflection alone after learning, and the set without a blob in camera 1.
      EXPECT_EQ(n.kept + n.no_blob + n.learning, n.sets);
      EXPECT_GE(n.no_blob, 1);
      EXPECT_GE(n.learning, 100);
      EXPECT_EQ(capture.sampleBlobs().size(), 50u);
      EXPECT_NEAR(capture.sampleBlobs().back().major_axis_px[0], 6.5, 1.0);
    } else {
      // Without a mask the reflection is a blob like the marker: one blob per camera during the
      // first 1.2 s (kept, wrongly: that is why the mask comes first), two afterwards.
      EXPECT_EQ(n.several_blobs, 50);
      EXPECT_EQ(n.learning, 0);
    }
  }
}

TEST(WaveCapture, ProgressShowsTheBarCountsAndBothGrids) {
  WaveCaptureOptions options;
  options.learn_mask = false;
  options.target_samples = 4;
  WaveCapture capture(320, 240, options);
  const auto images = discs({{{Vec2(10, 10)}, {Vec2(300, 230)}}});
  const std::array<ImageView, 2> views{images[0].view(), images[1].view()};
  capture.addImages(0, views);
  capture.addImages(10'000'000, views);
  const std::string text = progressText(capture, 8);
  EXPECT_NE(text.find("[####....] 2 / 4 samples"), std::string::npos) << text;
  EXPECT_NE(text.find("camera 0: 1 %"), std::string::npos) << text;
  // Camera 0's sample is in the top-left cell, camera 1's in the bottom-right one.
  EXPECT_NE(text.find("|.               |  |                |"), std::string::npos) << text;
  EXPECT_NE(text.find("|                |  |               .|"), std::string::npos) << text;
}

TEST(WaveCapture, SimulatedWaveCalibratesToTheSimulatedRig) {
  SimSource source(waveSource(0));
  source.start();
  WaveCaptureOptions options;
  options.target_samples = 2000;
  WaveCapture capture(0, 0, options);
  std::atomic<bool> stop{false};
  ASSERT_EQ(runCapture(source, capture, stop, {}), CaptureEnd::kTarget);
  const Rig& truth = source.simulator().rig();
  SelfCalibrationOptions solver;
  solver.baseline_m = truth.relativePose(0, 1).translation().norm();
  const SelfCalibrationResult result = selfCalibrate(capture.samples(), solver, "sim:wave");
  for (CameraIndex c = 0; c < 2; ++c) {
    const CameraReport& camera = result.cameras[static_cast<std::size_t>(c)];
    const double true_f = truth.camera(c).model.intrinsics().fx_px;
    // Within three of the solver's own standard deviations, and that is below 1 %.
    EXPECT_LT(std::abs(camera.focal_px - true_f), 3.0 * camera.focal_sigma_px + 0.5) << "camera " << c;
    EXPECT_LT(camera.focal_sigma_pct, 1.0);
    EXPECT_LT(camera.rms_px, 0.1);
  }
  const Pose3 T_true = truth.relativePose(0, 1);
  const Pose3 T_solved = result.rig.relativePose(0, 1);
  EXPECT_LT(radToDeg(Eigen::AngleAxisd(T_true.linear().transpose() * T_solved.linear()).angle()), 0.5);
  EXPECT_LT((T_true.translation() - T_solved.translation()).norm(), 0.01);
}

}  // namespace
}  // namespace fingertrack::calibration
