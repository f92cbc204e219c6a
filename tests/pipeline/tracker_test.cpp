// The tracker on rendered scenarios against the simulator's truth: the filter must do better
// than the raw markers and carry the pose through the paper's occlusion patterns.
#include "fingertrack/pipeline/tracker.hpp"

#include <cmath>

#include <gtest/gtest.h>

#include "fingertrack/sim/simulator.hpp"

namespace fingertrack {
namespace {

struct TrackingSummary {
  double tip_rmse_mm = 0.0;
  double raw_tip_rmse_mm = 0.0;
  double tracked_fraction = 0.0;
  bool all_finite = true;
};

TrackingSummary track(const std::string& scenario, int frames) {
  sim::ScenarioSpec spec = sim::scenarioByName(scenario);
  spec.frames = frames;
  const GloveModel glove;
  sim::Simulator simulator(sim::makeRig(), glove, spec);
  Tracker tracker(simulator.rig(), glove);
  std::vector<Image> images;
  std::vector<ImageView> views;
  sim::FrameTruth truth;
  TrackingSummary summary;
  double tip_sq = 0.0, raw_sq = 0.0;
  int tip_n = 0, raw_n = 0, tracked = 0;
  for (int i = 0; i < frames; ++i) {
    simulator.render(i, images, truth);
    views.clear();
    for (const Image& image : images) views.push_back(image.view());
    const TrackStep& step = tracker.process(truth.t_ns, views);
    const Vec3 true_tip = truth.T_world_tip.translation();
    if (step.reconstruction.chain.full()) {
      const Pose3 raw_tip = tipPose(glove, chainPoseFromMarkers(step.reconstruction.chain.positions));
      raw_sq += (raw_tip.translation() - true_tip).squaredNorm();
      ++raw_n;
    }
    summary.all_finite = summary.all_finite && step.filter.tip.matrix().allFinite() &&
                         step.filter.tip_position_covariance.allFinite();
    if (step.filter.state != TrackingState::kTracking) continue;
    const double error = (step.filter.tip.translation() - true_tip).norm();
    tip_sq += error * error;
    ++tip_n;
    if (error <= 0.005) ++tracked;
  }
  summary.tip_rmse_mm = tip_n ? 1e3 * std::sqrt(tip_sq / tip_n) : INFINITY;
  summary.raw_tip_rmse_mm = raw_n ? 1e3 * std::sqrt(raw_sq / raw_n) : INFINITY;
  summary.tracked_fraction = static_cast<double>(tracked) / frames;
  return summary;
}

TEST(Tracker, FilteredTipBeatsRawMarkersWhenSlow) {
  const TrackingSummary s = track("slow", 600);
  RecordProperty("tip_rmse_mm", std::to_string(s.tip_rmse_mm));
  RecordProperty("raw_tip_rmse_mm", std::to_string(s.raw_tip_rmse_mm));
  EXPECT_TRUE(s.all_finite);
  EXPECT_LE(s.tip_rmse_mm, s.raw_tip_rmse_mm);
  EXPECT_GE(s.tracked_fraction, 0.99);
  std::printf("slow: tip %.3f mm, raw tip %.3f mm, tracked %.4f\n", s.tip_rmse_mm,
              s.raw_tip_rmse_mm, s.tracked_fraction);
}

TEST(Tracker, OcclusionPatternsStayTracked) {
  const TrackingSummary s = track("occlusion", 1500);
  EXPECT_TRUE(s.all_finite);
  EXPECT_GE(s.tracked_fraction, 0.99);
  std::printf("occlusion: tip %.3f mm, raw tip %.3f mm, tracked %.4f\n", s.tip_rmse_mm,
              s.raw_tip_rmse_mm, s.tracked_fraction);
}

}  // namespace
}  // namespace fingertrack

namespace fingertrack {
namespace {

// A recorded run (blobs only) must replay to the same outputs bit for bit: the daemon's
// `blobs:` source depends on it.
TEST(Tracker, BlobsReplayGivesBitIdenticalOutputs) {
  sim::ScenarioSpec spec = sim::scenarioByName("clutter20");
  spec.frames = 120;
  const GloveModel glove;
  sim::Simulator simulator(sim::makeRig(), glove, spec);
  Tracker from_images(simulator.rig(), glove);
  Tracker from_blobs(simulator.rig(), glove);
  std::vector<Image> images;
  std::vector<ImageView> views;
  sim::FrameTruth truth;
  int tracked = 0;
  for (int i = 0; i < spec.frames; ++i) {
    simulator.render(i, images, truth);
    views.clear();
    for (const Image& image : images) views.push_back(image.view());
    const TrackStep& a = from_images.process(truth.t_ns, views);
    const std::vector<std::vector<Blob>> blobs = a.reconstruction.blobs;
    const TrackStep& b = from_blobs.processBlobs(truth.t_ns, blobs);
    ASSERT_EQ(a.filter.state, b.filter.state) << "frame " << i;
    EXPECT_EQ(a.filter.tip.matrix(), b.filter.tip.matrix()) << "frame " << i;
    EXPECT_EQ(a.filter.tip_position_covariance, b.filter.tip_position_covariance);
    EXPECT_EQ(a.filter.predicted_tip.matrix(), b.filter.predicted_tip.matrix());
    EXPECT_EQ(a.grab.strength, b.grab.strength);
    EXPECT_EQ(a.reconstruction.chain.foundCount(), b.reconstruction.chain.foundCount());
    tracked += a.filter.state == TrackingState::kTracking ? 1 : 0;
  }
  EXPECT_GT(tracked, spec.frames / 2);
}

}  // namespace
}  // namespace fingertrack

namespace fingertrack {
namespace {

// The daemon's static-reflection mask: blobs inside its circles never reach the matcher, on the
// image path and the recorded-blobs path alike; everything else is untouched.
TEST(Tracker, StaticMaskRemovesExactlyTheMaskedBlobs) {
  sim::ScenarioSpec spec = sim::scenarioByName("clutter20");
  spec.frames = 3;
  const GloveModel glove;
  sim::Simulator simulator(sim::makeRig(), glove, spec);
  ASSERT_FALSE(simulator.staticReflections().empty());
  std::vector<Image> images;
  std::vector<ImageView> views;
  sim::FrameTruth truth;
  simulator.render(1, images, truth);
  for (const Image& image : images) views.push_back(image.view());

  Tracker plain(simulator.rig(), glove);
  const std::vector<std::vector<Blob>> all = plain.process(truth.t_ns, views).reconstruction.blobs;
  StaticMask mask(simulator.rig().cameraCount());
  std::vector<std::size_t> expected(all.size());
  for (CameraIndex c = 0; c < simulator.rig().cameraCount(); ++c) {
    for (const Vec3& reflection : simulator.staticReflections())
      if (const auto pixel = simulator.rig().project(c, reflection)) mask.add(c, {*pixel, 4.0});
    for (const Blob& blob : all[static_cast<std::size_t>(c)])
      expected[static_cast<std::size_t>(c)] += mask.masked(c, blob.centroid_px) ? 0 : 1;
  }
  Tracker masked(simulator.rig(), glove);
  masked.setStaticMask(mask);
  const TrackStep& from_images = masked.process(truth.t_ns, views);
  Tracker masked_blobs(simulator.rig(), glove);
  masked_blobs.setStaticMask(mask);
  const TrackStep& from_blobs = masked_blobs.processBlobs(truth.t_ns, all);
  std::size_t removed = 0;
  for (std::size_t c = 0; c < all.size(); ++c) {
    EXPECT_EQ(from_images.reconstruction.blobs[c].size(), expected[c]);
    EXPECT_EQ(from_blobs.reconstruction.blobs[c].size(), expected[c]);
    for (const Blob& blob : from_images.reconstruction.blobs[c])
      EXPECT_FALSE(mask.masked(static_cast<CameraIndex>(c), blob.centroid_px));
    removed += all[c].size() - expected[c];
  }
  EXPECT_GE(removed, 4u) << "the static reflections in view should have been removed";
  EXPECT_TRUE(from_images.reconstruction.chain.full());
}

}  // namespace
}  // namespace fingertrack
