// StaticMaskLearner on synthetic blob streams whose ground truth is known: static reflections
// (with centroid noise and some flicker), moving marker blobs, a marker that rests and then
// moves, and random glints.
#include "fingertrack/vision/static_mask.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack {
namespace {

constexpr TimeNs kPeriodNs = 33'333'333;

Blob blobAt(const Vec2& p) {
  Blob blob;
  blob.centroid_px = p;
  blob.area_px = 12;
  return blob;
}

struct Scene {
  /// Per camera, the static reflections.
  std::vector<std::vector<Vec2>> reflections{
      {{100.0, 100.0}, {320.5, 240.25}, {600.0, 50.0}},
      {{50.0, 400.0}, {200.0, 200.0}}};
  std::mt19937 rng{11};

  /// Marker k of camera c at frame f: moving 3 px per frame; marker 0 of camera 0 passes 4 px
  /// from the reflection at (320.5, 240.25) around frame 15.
  Vec2 marker(int c, int k, int f) const {
    if (c == 0 && k == 0) return {320.5 - 45.0 + 3.0 * f, 244.25};
    return {150.0 + 40.0 * k + 3.0 * f, 300.0 + 20.0 * c - 2.0 * f};
  }

  std::vector<Blob> frame(int c, int f) {
    std::normal_distribution<double> noise(0.0, 0.05);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    std::vector<Blob> blobs;
    for (const Vec2& r : reflections[static_cast<size_t>(c)]) {
      if (unit(rng) < 0.05) continue;  // flicker: a reflection missing from 5 % of frames
      blobs.push_back(blobAt(r + Vec2(noise(rng), noise(rng))));
    }
    for (int k = 0; k < 4; ++k) blobs.push_back(blobAt(marker(c, k, f)));
    // A marker that rests for the first half second, then moves away.
    blobs.push_back(blobAt(f < 15 ? Vec2(500.0, 400.0) : Vec2(500.0 + 4.0 * (f - 15), 400.0)));
    for (int g = 0; g < 6; ++g) blobs.push_back(blobAt({unit(rng) * 640.0, unit(rng) * 480.0}));
    std::shuffle(blobs.begin(), blobs.end(), rng);
    return blobs;
  }
};

/// Feeds frames [from, to) of both cameras.
StaticMask learn(Scene& scene, StaticMaskLearner& learner, int from, int to) {
  for (int f = from; f < to; ++f) {
    for (int c = 0; c < 2; ++c) learner.addFrame(c, 5'000'000'000 + f * kPeriodNs, scene.frame(c, f));
  }
  return learner.result();
}

TEST(StaticMaskLearner, FindsExactlyTheStaticReflections) {
  Scene scene;
  StaticMaskLearner learner(2);
  learn(scene, learner, 0, 30);
  EXPECT_FALSE(learner.complete()) << "30 frames at 30 fps do not reach past 1 s";
  const StaticMask mask = learn(scene, learner, 30, 40);
  EXPECT_TRUE(learner.complete());
  for (int c = 0; c < 2; ++c) {
    const auto& truth = scene.reflections[static_cast<size_t>(c)];
    const auto& circles = mask.circles(c);
    ASSERT_EQ(circles.size(), truth.size()) << "camera " << c;
    for (const Vec2& r : truth) {
      const auto found = std::find_if(circles.begin(), circles.end(), [&](const MaskCircle& m) {
        return (m.centre_px - r).norm() < 0.05;
      });
      ASSERT_NE(found, circles.end()) << "camera " << c << " reflection " << r.transpose();
      EXPECT_GT(found->radius_px, 1.5);
      EXPECT_LT(found->radius_px, 2.0);
    }
  }
}

TEST(StaticMaskLearner, FramesAfterTheWindowAreIgnoredAndResetStartsOver) {
  Scene scene;
  StaticMaskLearner learner(2);
  learn(scene, learner, 0, 32);  // frame 31 is past the 1 s window
  ASSERT_TRUE(learner.complete());
  // A new reflection appearing after the window is not learnt...
  scene.reflections[0].push_back({10.0, 10.0});
  EXPECT_EQ(learn(scene, learner, 32, 64).circles(0).size(), 3u);
  // ...until learning is requested again.
  learner.reset();
  EXPECT_FALSE(learner.complete());
  EXPECT_EQ(learn(scene, learner, 64, 96).circles(0).size(), 4u);
}

TEST(StaticMask, MarkersNearAReflectionAreKeptAndOnlyMaskedBlobsRemoved) {
  Scene scene;
  StaticMaskLearner learner(2);
  const StaticMask mask = learn(scene, learner, 0, 31);
  // Marker 0 of camera 0 passes 4 px from a reflection; the resting marker moved on.
  for (int f = 0; f < 31; ++f) {
    EXPECT_FALSE(mask.masked(0, scene.marker(0, 0, f))) << "frame " << f;
  }
  EXPECT_FALSE(mask.masked(0, {520.0, 400.0}));
  EXPECT_TRUE(mask.masked(0, {320.5 + 1.0, 240.25}));
  EXPECT_FALSE(mask.masked(1, {320.5, 240.25})) << "masks are per camera";
  EXPECT_FALSE(mask.masked(7, {100.0, 100.0})) << "an unknown camera masks nothing";

  std::vector<Blob> blobs{blobAt({1.0, 1.0}), blobAt({100.2, 99.9}), blobAt({2.0, 2.0}),
                          blobAt({600.0, 50.0}), blobAt({3.0, 3.0})};
  const Blob* storage = blobs.data();
  mask.removeMasked(0, blobs);
  ASSERT_EQ(blobs.size(), 3u);
  EXPECT_EQ(blobs.data(), storage) << "in place";
  for (size_t i = 0; i < 3; ++i) EXPECT_EQ(blobs[i].centroid_px.x(), static_cast<double>(i + 1));
}

std::string tempPath(const std::string& name) {
  const char* dir = std::getenv("TMPDIR");
  return std::string(dir ? dir : "/tmp") + "/static_mask_test_" + name;
}

TEST(StaticMask, SaveLoadRoundTrip) {
  StaticMask mask(3);
  mask.add(0, {{100.25, 200.5}, 1.75});
  mask.add(0, {{10.0, 20.0}, 3.0});
  mask.add(2, {{639.5, 0.125}, 2.0});
  const std::string path = tempPath("roundtrip.yaml");
  saveStaticMask(path, mask);
  const StaticMask loaded = loadStaticMask(path);
  std::remove(path.c_str());
  ASSERT_EQ(loaded.cameraCount(), 3);
  EXPECT_EQ(loaded.size(), 3u);
  EXPECT_TRUE(loaded.circles(1).empty());
  for (int c : {0, 2}) {
    ASSERT_EQ(loaded.circles(c).size(), mask.circles(c).size());
    for (size_t i = 0; i < mask.circles(c).size(); ++i) {
      EXPECT_EQ(loaded.circles(c)[i].centre_px, mask.circles(c)[i].centre_px);
      EXPECT_EQ(loaded.circles(c)[i].radius_px, mask.circles(c)[i].radius_px);
    }
  }
}

void expectInputError(const std::string& name, const std::string& text, const std::string& key,
                      const std::string& value) {
  const std::string path = tempPath(name);
  std::ofstream(path) << text;
  try {
    loadStaticMask(path);
    ADD_FAILURE() << name << ": no InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.key(), key);
    EXPECT_EQ(e.value(), value);
  }
  std::remove(path.c_str());
}

TEST(StaticMask, BadFilesAreInputErrorsNamingFileKeyAndValue) {
  const std::string good_camera1 = "camera1:\n  circles: 0\n";
  expectInputError("radius.yaml",
                   "%YAML:1.0\ncamera_count: 2\ncamera0:\n  circles: 1\n"
                   "  circles_px: [10.0, 20.0, -1.0]\n" + good_camera1,
                   "camera0.circles_px[0,2]", "-1");
  expectInputError("unknown.yaml",
                   "%YAML:1.0\ncamera_count: 2\ncamera0:\n  circles: 0\n  radius: 3\n" + good_camera1,
                   "camera0.radius", "3");
  expectInputError("count.yaml", "%YAML:1.0\ncamera_count: 0\n", "camera_count", "0");
  expectInputError("missing.yaml", "%YAML:1.0\ncamera_count: 2\ncamera0:\n  circles: 0\n",
                   "camera1", "(missing)");
  expectInputError("rows.yaml",
                   "%YAML:1.0\ncamera_count: 2\ncamera0:\n  circles: 2\n"
                   "  circles_px: [10.0, 20.0, 1.0]\n" + good_camera1,
                   "camera0.circles_px", "(3 numbers)");
}

TEST(StaticMaskLearner, InvalidOptionsAreInputErrors) {
  StaticMaskOptions options;
  options.min_presence_pct = 0.0;
  EXPECT_THROW(StaticMaskLearner(2, options), InputError);
  EXPECT_THROW(StaticMaskLearner(0), InputError);
}

}  // namespace
}  // namespace fingertrack
