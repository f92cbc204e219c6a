// PairSegmenter gives exactly segment()'s blobs for both images, whichever thread segmented
// image 1, over many pairs in a row (the hand-over between caller and worker repeats each pair).
#include "fingertrack/vision/pair_segmenter.hpp"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace fingertrack {
namespace {

Image speckle(int width, int height, unsigned seed) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution lit(0.01);
  std::uniform_int_distribution<int> bright(191, 255), dark(0, 190);
  Image image(width, height);
  for (auto& pixel : image.pixels) pixel = static_cast<std::uint8_t>(lit(rng) ? bright(rng) : dark(rng));
  return image;
}

bool sameBlobs(const std::vector<Blob>& a, const std::vector<Blob>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].centroid_px != b[i].centroid_px || a[i].weight != b[i].weight ||
        a[i].area_px != b[i].area_px || a[i].min_x != b[i].min_x || a[i].max_y != b[i].max_y ||
        a[i].major_axis_px != b[i].major_axis_px)
      return false;
  }
  return true;
}

void expectSameAsSegment(bool use_worker) {
  std::vector<Image> images;
  for (unsigned i = 0; i < 6; ++i) images.push_back(speckle(320 + 64 * static_cast<int>(i), 200, i));
  SegmentOptions options;
  options.min_area_px = 1;
  PairSegmenter pairs(use_worker);
  SegmentScratch scratch;
  std::vector<Blob> out0, out1, expected0, expected1;
  constexpr int kPairs = 400;
  int mismatches = 0;
  for (int p = 0; p < kPairs; ++p) {
    const Image& a = images[static_cast<size_t>(p) % images.size()];
    const Image& b = images[static_cast<size_t>(p + 1) % images.size()];
    pairs.segment(a.view(), b.view(), options, out0, out1);
    segment(a.view(), options, scratch, expected0);
    segment(b.view(), options, scratch, expected1);
    ASSERT_FALSE(expected1.empty());
    mismatches += sameBlobs(out0, expected0) && sameBlobs(out1, expected1) ? 0 : 1;
  }
  EXPECT_EQ(mismatches, 0);
  EXPECT_EQ(pairs.workerPairs() + pairs.takenBackPairs(), use_worker ? kPairs : 0);
  std::printf("worker %lld pairs, taken back %lld\n", static_cast<long long>(pairs.workerPairs()),
              static_cast<long long>(pairs.takenBackPairs()));
}

TEST(PairSegmenter, WithWorkerSameBlobsAsSegment) { expectSameAsSegment(true); }

TEST(PairSegmenter, WithoutWorkerSameBlobsAsSegment) { expectSameAsSegment(false); }

TEST(PairSegmenter, StartsAndStopsWithoutAPair) {
  for (int i = 0; i < 20; ++i) PairSegmenter pairs;
  SUCCEED() << "no hang in the destructor";
}

}  // namespace
}  // namespace fingertrack
