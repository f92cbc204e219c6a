// The tracking step allocates nothing once its buffers have grown to the scene: segmentation,
// candidates near the prior and the full search, matching, the filter and the gesture. A binary
// of its own, because it replaces malloc for the whole process.
#include <gtest/gtest.h>

#include <vector>

#include "fingertrack/pipeline/tracker.hpp"
#include "fingertrack/sim/simulator.hpp"

#include "../support/malloc_counter.hpp"

namespace fingertrack {
namespace {

void expectNoAllocationPerStep(bool segment_on_two_cores) {
  constexpr int kPairs = 24;
  sim::ScenarioSpec spec = sim::scenarioByName("clutter50");
  spec.frames = kPairs;
  const GloveModel glove;
  sim::Simulator simulator(sim::makeRig(), glove, spec);
  std::vector<std::vector<Image>> pairs(kPairs);
  sim::FrameTruth truth;
  for (int i = 0; i < kPairs; ++i) simulator.render(i, pairs[static_cast<size_t>(i)], truth);
  const TimeNs period_ns = simulator.frameTime(1) - simulator.frameTime(0);

  TrackerOptions options;
  options.reconstruction.segment_on_two_cores = segment_on_two_cores;
  Tracker tracker(simulator.rig(), glove, options);  // a worker thread starts here, if asked
  std::vector<ImageView> views(2);
  std::int64_t step = 0;
  int full_chains = 0, near_prior = 0;
  // Forwards and backwards through the pairs, so the motion stays continuous (it reverses).
  const auto pass = [&](bool forwards) {
    for (int k = 0; k < kPairs; ++k, ++step) {
      const auto& pair = pairs[static_cast<size_t>(forwards ? k : kPairs - 1 - k)];
      views[0] = pair[0].view();
      views[1] = pair[1].view();
      const TrackStep& s = tracker.process(step * period_ns, views);
      full_chains += s.reconstruction.chain.full() ? 1 : 0;
      near_prior += s.reconstruction.candidates_near_prior ? 1 : 0;
    }
  };
  pass(true);
  pass(false);
  full_chains = near_prior = 0;
  g_allocations = 0;
  g_counting = true;
  for (int round = 0; round < 2; ++round) {
    pass(true);
    pass(false);
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_GT(full_chains, 3 * kPairs);
  EXPECT_GT(near_prior, 3 * kPairs) << "the steps must run the search near the prior";
}

TEST(TrackerAllocation, NothingPerStepOnceGrownInClutter) {
#if defined(FT_UNDER_ASAN)
  GTEST_FAIL() << "cannot count allocations under AddressSanitizer";
#endif
  expectNoAllocationPerStep(false);
}

TEST(TrackerAllocation, NothingPerStepOnceGrownWithTwoCoreSegmentation) {
#if defined(FT_UNDER_ASAN)
  GTEST_FAIL() << "cannot count allocations under AddressSanitizer";
#endif
  expectNoAllocationPerStep(true);
}

}  // namespace
}  // namespace fingertrack
