// segment() allocates nothing once its scratch and output have grown to the scene, with every
// kernel. A binary of its own, because it replaces malloc for the whole process.
#include <gtest/gtest.h>

#include <vector>

#include "fingertrack/sim/simulator.hpp"
#include "fingertrack/vision/pair_segmenter.hpp"
#include "fingertrack/vision/segmentation_kernels.hpp"

#include "../support/malloc_counter.hpp"

namespace fingertrack {
namespace {

/// Stereo pairs of the cluttered scenario: markers, halos, glints.
std::vector<std::vector<Image>> clutteredPairs(int count) {
  sim::ScenarioSpec spec = sim::scenarioByName("clutter20");
  spec.frames = count;
  sim::Simulator simulator(sim::makeRig(), GloveModel{}, spec);
  std::vector<std::vector<Image>> pairs(static_cast<size_t>(count));
  sim::FrameTruth truth;
  for (int i = 0; i < count; ++i) simulator.render(i, pairs[static_cast<size_t>(i)], truth);
  return pairs;
}

TEST(SegmentationAllocation, NothingPerFrameOnceGrown) {
#if defined(FT_UNDER_ASAN)
  GTEST_FAIL() << "cannot count allocations under AddressSanitizer";
#endif
  std::vector<Image> frames;
  for (const auto& pair : clutteredPairs(4)) frames.insert(frames.end(), pair.begin(), pair.end());
  for (const SegmentKernel kernel :
       {SegmentKernel::kScalar, SegmentKernel::kAvx2, SegmentKernel::kAvx512, SegmentKernel::kAuto}) {
    SCOPED_TRACE(segmentKernelName(kernel));
    SegmentScratch scratch;
    std::vector<Blob> blobs;
    // Growing to the scene: every frame once.
    for (const Image& frame : frames) segmentWith(kernel, frame.view(), SegmentOptions{}, scratch, blobs);
    g_allocations = 0;
    g_counting = true;
    std::size_t found = 0;
    for (int round = 0; round < 3; ++round) {
      for (const Image& frame : frames) {
        segmentWith(kernel, frame.view(), SegmentOptions{}, scratch, blobs);
        found += blobs.size();
      }
    }
    g_counting = false;
    EXPECT_EQ(g_allocations.load(), 0);
    EXPECT_GE(found, 3 * frames.size() * 4) << "the frames must hold the glove's markers";
  }
}

TEST(SegmentationAllocation, PairSegmenterNothingPerPairOnceGrown) {
#if defined(FT_UNDER_ASAN)
  GTEST_FAIL() << "cannot count allocations under AddressSanitizer";
#endif
  const std::vector<std::vector<Image>> pairs = clutteredPairs(6);
  PairSegmenter segmenter;  // the worker thread starts here, before counting
  std::vector<Blob> out0, out1;
  const auto all = [&] {
    for (const auto& pair : pairs) segmenter.segment(pair[0].view(), pair[1].view(), SegmentOptions{}, out0, out1);
  };
  all();
  g_allocations = 0;
  g_counting = true;
  for (int round = 0; round < 5; ++round) all();
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_EQ(segmenter.workerPairs() + segmenter.takenBackPairs(), 6 * static_cast<std::int64_t>(pairs.size()));
}

}  // namespace
}  // namespace fingertrack
