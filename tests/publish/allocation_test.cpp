// The per-frame publishing path allocates nothing once its buffers have grown: message
// conversion, encoding and lcm_publish, on the caller's thread and on the publish thread.
// A binary of its own, because it replaces malloc for the whole process.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>

#include "fingertrack/publish/step_publisher.hpp"
#include "publish_test_support.hpp"

#include "../support/malloc_counter.hpp"

namespace fingertrack {
namespace {

void expectNoAllocationPerFrame(bool threaded) {
#if defined(FT_UNDER_ASAN)
  GTEST_FAIL() << "cannot count allocations under AddressSanitizer";
#endif
  LcmPublisher publisher({.threaded = threaded});
  StepPublisher steps(publisher, test::sampleGlove());
  std::vector<std::vector<Blob>> blobs(2, std::vector<Blob>(6));
  const std::vector<std::int64_t> sequences{1, 2};
  blobs_t blob_message;
  status_t status_message;
  TrackerStatus status;
  status.cameras.resize(2);
  status.source = "allocation test source";
  auto frame = [&](int i) {
    const TrackStep step = test::sampleStep(i);
    const FrameMetadata metadata{step.filter.t, 0, i};
    EXPECT_TRUE(steps.publish(step, metadata, monotonicNowNs()));
    toBlobs(metadata, blobs, sequences, blob_message);
    EXPECT_TRUE(publisher.publish(kBlobsChannel, blob_message));
    toStatus(status, status_message);
    EXPECT_TRUE(publisher.publish(kStatusChannel, status_message));
  };
  // sampleStep itself allocates nothing: TrackStep holds fixed-size values only.
  for (int i = 0; i < 20; ++i) frame(i);
  publisher.flush();
  g_allocations = 0;
  g_counting = true;
  for (int i = 20; i < 220; ++i) frame(i);
  publisher.flush();
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_EQ(publisher.stats().failed, 0);
}

TEST(PublishAllocation, SynchronousPathAllocatesNothingPerFrame) {
  FT_RUN_IN_PRIVATE_NETNS();
  expectNoAllocationPerFrame(false);
}

TEST(PublishAllocation, ThreadedPathAllocatesNothingPerFrame) {
  FT_RUN_IN_PRIVATE_NETNS();
  expectNoAllocationPerFrame(true);
}

}  // namespace
}  // namespace fingertrack
