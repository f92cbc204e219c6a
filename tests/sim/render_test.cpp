#include <gtest/gtest.h>

#include <cmath>

#include "fingertrack/sim/simulator.hpp"

namespace fingertrack::sim {
namespace {

ScenarioSpec shortSpec(const std::string& name, int frames = 40) {
  ScenarioSpec spec = scenarioByName(name);
  spec.frames = frames;
  return spec;
}

/// Clean images for measurement: no noise and a black scene (the blob is all there is).
RenderOptions cleanOptions() {
  RenderOptions o;
  o.noise_free = true;
  o.scene_max_dn = 0.0;
  o.scene_ambient_dn = 0.0;
  return o;
}

TEST(Simulator, SameSeedGivesTheSameBytesInAnyRenderOrder) {
  Simulator a(makeRig(), GloveModel{}, shortSpec("clutter20"));
  Simulator b(makeRig(), GloveModel{}, shortSpec("clutter20"));
  std::vector<Image> first, second, other;
  FrameTruth truth;
  a.render(7, first, truth);
  b.render(3, other, truth);  // b has rendered something else first
  b.render(7, second, truth);
  ASSERT_EQ(first.size(), 2u);
  for (size_t c = 0; c < first.size(); ++c) EXPECT_EQ(first[c].pixels, second[c].pixels);
  a.render(3, first, truth);
  for (size_t c = 0; c < first.size(); ++c) EXPECT_EQ(first[c].pixels, other[c].pixels);

  ScenarioSpec reseeded = shortSpec("clutter20");
  reseeded.seed += 1;
  Simulator d(makeRig(), GloveModel{}, reseeded);
  d.render(7, other, truth);
  EXPECT_NE(other[0].pixels, second[0].pixels);
}

TEST(Simulator, TruthAgreesWithTheRigAndTheGloveKinematics) {
  const Rig rig = makeRig();
  const GloveModel glove;
  Simulator sim(rig, glove, shortSpec("fast", 200));
  for (int i = 0; i < sim.frameCount(); i += 17) {
    const FrameTruth t = sim.truth(i);
    EXPECT_EQ(t.t_ns, static_cast<TimeNs>(std::llround(i * 1e9 / 120.0)));
    const MarkerSet markers = markerPositions(glove, t.pose);
    EXPECT_TRUE(tipPose(glove, t.pose).isApprox(t.T_world_tip, 1e-12));
    ASSERT_EQ(t.projected_px.size(), 2u);
    for (int c = 0; c < 2; ++c)
      for (int m = 0; m < kMarkerCount; ++m) {
        EXPECT_NEAR((markers[m] - t.markers[m]).norm(), 0.0, 1e-12);
        const auto px = rig.project(c, t.markers[m]);
        ASSERT_TRUE(px);
        EXPECT_NEAR((*px - t.projected_px[c][m]).norm(), 0.0, 1e-9);
        // The image radius follows perspective: ball radius · f / depth.
        const double depth = (rig.camera(c).T_world_cam.inverse() * t.markers[m]).z();
        EXPECT_NEAR(t.radius_px[c][m], 0.5 * glove.ball_diameter * 1108.5 / depth,
                    0.08 * t.radius_px[c][m]);
      }
  }
}

/// (I − threshold)-weighted centroid of the pixels above threshold within `window` of `centre`.
Vec2 thresholdCentroid(const Image& image, const Vec2& centre, double window, int threshold) {
  double w = 0.0, wx = 0.0, wy = 0.0;
  for (int y = static_cast<int>(centre.y() - window); y <= static_cast<int>(centre.y() + window) + 1; ++y)
    for (int x = static_cast<int>(centre.x() - window); x <= static_cast<int>(centre.x() + window) + 1; ++x) {
      if (x < 0 || y < 0 || x >= image.width_px || y >= image.height_px) continue;
      if (std::hypot(x - centre.x(), y - centre.y()) > window) continue;
      const int v = image.row(y)[x];
      if (v <= threshold) continue;
      w += v - threshold;
      wx += (v - threshold) * x;
      wy += (v - threshold) * y;
    }
  return w > 0.0 ? Vec2(wx / w, wy / w) : Vec2(std::nan(""), std::nan(""));
}

TEST(Simulator, NoiseFreeBlobCentroidIsWithinThreeHundredthsOfAPixelOfTruth) {
  const Rig rig = makeRig();
  RenderOptions options = cleanOptions();
  // Neighbouring markers' halos overlap and pull centroids apart (up to ~0.13 px at 10 px, a
  // physical effect the benchmark keeps); this test isolates the rendering of one blob.
  options.halo_fraction = 0.0;
  // A low threshold: the kink of max(I − t, 0) itself pixel-locks small blobs (0.04 px at 4 px
  // with t = 60), which is a property of thresholded centroids, not of the renderer.
  constexpr int kThreshold = 20;
  for (double diameter_px : {4.0, 6.0, 8.0, 10.0, 12.0}) {
    GloveModel glove;
    // About 1.05 m from the cameras: f / depth ≈ 1055 px per metre.
    glove.ball_diameter = diameter_px / 1055.0;
    Simulator sim(rig, glove, shortSpec("slow", 600), options);
    std::vector<Image> images;
    FrameTruth truth;
    double worst = 0.0, mean_diameter = 0.0;
    int measured = 0;
    for (int i = 0; i < sim.frameCount(); i += 23) {
      sim.render(i, images, truth);
      for (int c = 0; c < 2; ++c)
        for (int m = 0; m < kMarkerCount; ++m) {
          if (!truth.visible[c][m]) continue;
          const Vec2& p = truth.projected_px[c][m];
          const Vec2 centroid =
              thresholdCentroid(images[c], p, truth.radius_px[c][m] + 1.5, kThreshold);
          worst = std::max(worst, (centroid - p).norm());
          mean_diameter += 2.0 * truth.radius_px[c][m];
          ++measured;
        }
    }
    ASSERT_GT(measured, 100);
    mean_diameter /= measured;
    EXPECT_NEAR(mean_diameter, diameter_px, 0.15 * diameter_px);
    EXPECT_LT(worst, 0.03) << "diameter " << diameter_px << " px";
  }
}

TEST(Simulator, OccludedMarkersAreNotDrawn) {
  Simulator sim(makeRig(), GloveModel{}, scenarioByName("occlusion"), cleanOptions());
  std::vector<Image> images;
  FrameTruth truth;
  int checked = 0;
  for (int i = 0; i < sim.frameCount() && checked < 20; i += 7) {
    const FrameTruth t = sim.truth(i);
    for (int c = 0; c < 2; ++c)
      for (int m = 0; m < kMarkerCount; ++m) {
        if (!t.occluded[c][m]) continue;
        EXPECT_FALSE(t.visible[c][m]);
        sim.render(i, images, truth);
        const Vec2& p = truth.projected_px[c][m];
        const int v = images[c].row(static_cast<int>(std::lround(p.y())))[static_cast<int>(std::lround(p.x()))];
        EXPECT_LT(v, 60) << "hidden marker " << m << " drawn in camera " << c << " frame " << i;
        ++checked;
      }
  }
  EXPECT_GT(checked, 0);
}

TEST(Simulator, TouchingBlobsAreRenderedAsOneAndFlaggedMerged) {
  GloveModel glove;
  glove.ball_diameter = 0.019;  // p2–p3 are 20 mm apart: their images nearly always touch
  Simulator sim(makeRig(), glove, shortSpec("static", 10), cleanOptions());
  std::vector<Image> images;
  FrameTruth truth;
  int merged_pairs = 0;
  for (int i = 0; i < sim.frameCount(); ++i) {
    sim.render(i, images, truth);
    for (int c = 0; c < 2; ++c)
      for (int a = 0; a < kMarkerCount; ++a)
        for (int b = a + 1; b < kMarkerCount; ++b) {
          const Vec2 pa = truth.projected_px[c][a];
          const Vec2 pb = truth.projected_px[c][b];
          const bool touching = (pa - pb).norm() < truth.radius_px[c][a] + truth.radius_px[c][b] + 1.0;
          if (!touching) continue;
          ++merged_pairs;
          EXPECT_FALSE(truth.visible[c][a]);
          EXPECT_FALSE(truth.visible[c][b]);
          // The gap between them is bright: a segmentation sees one blob.
          for (double s = 0.0; s <= 1.0; s += 0.05) {
            const Vec2 q = pa + s * (pb - pa);
            EXPECT_GT(images[c].row(static_cast<int>(std::lround(q.y())))[static_cast<int>(std::lround(q.x()))], 60);
          }
        }
  }
  EXPECT_GT(merged_pairs, 0);
}

TEST(Simulator, VisibilityFlagsFollowTheMergeRuleAgainstClutter) {
  Simulator sim(makeRig(), GloveModel{}, shortSpec("clutter20", 3000));
  std::vector<ClutterBlob> clutter;
  int merged_with_clutter = 0;
  for (int i = 0; i < sim.frameCount(); ++i) {
    const FrameTruth t = sim.truth(i);
    for (int c = 0; c < 2; ++c) {
      sim.clutter(i, c, clutter);
      for (int m = 0; m < kMarkerCount; ++m) {
        bool near_clutter = false;
        for (const ClutterBlob& b : clutter)
          near_clutter = near_clutter || (b.centre_px - t.projected_px[c][m]).norm() <
                                             b.radius_px + t.radius_px[c][m] + 1.0;
        if (near_clutter) {
          ++merged_with_clutter;
          EXPECT_FALSE(t.visible[c][m]) << "frame " << i;
        }
      }
    }
  }
  EXPECT_GT(merged_with_clutter, 0) << "3000 frames with 20 clutter blobs should hit a marker";
}

TEST(Simulator, NoisyFramesHaveSaturatedBlobsOnADimBackground) {
  Simulator sim(makeRig(), GloveModel{}, shortSpec("static", 5));
  std::vector<Image> images;
  FrameTruth truth;
  sim.render(2, images, truth);
  ASSERT_TRUE(truth.allVisible());
  for (int c = 0; c < 2; ++c) {
    long above_threshold = 0;
    for (std::uint8_t v : images[c].pixels) above_threshold += v > 60 ? 1 : 0;
    // Only the four blobs (area ≈ π r² each) exceed the threshold.
    double blob_area = 0.0;
    for (int m = 0; m < kMarkerCount; ++m) blob_area += kPi * std::pow(truth.radius_px[c][m] + 1.0, 2);
    EXPECT_LT(above_threshold, blob_area);
    EXPECT_GT(above_threshold, 0.4 * blob_area);
    int peak = 0;
    for (int m = 0; m < kMarkerCount; ++m) {
      const Vec2& p = truth.projected_px[c][m];
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx)
          peak = std::max<int>(peak, images[c].row(static_cast<int>(p.y()) + dy)[static_cast<int>(p.x()) + dx]);
    }
    EXPECT_EQ(peak, 255) << "shot noise saturates part of the plateau";
  }
}

TEST(RenderOptions, ValidateNamesTheBadKey) {
  RenderOptions o;
  o.blur_sigma_px = -1.0;
  const Violations v = o.validate();
  ASSERT_EQ(v.size(), 1u);
  EXPECT_EQ(v.front().key, "blur_sigma_px");
}

}  // namespace
}  // namespace fingertrack::sim
