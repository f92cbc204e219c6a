// The per-frame publishing path allocates nothing once its buffers have grown: message
// conversion, encoding and lcm_publish, on the caller's thread and on the publish thread.
// A binary of its own, because it replaces malloc for the whole process.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>

#include "fingertrack/publish/step_publisher.hpp"
#include "publish_test_support.hpp"

// Counts heap allocations of the whole process while armed (glibc: the real allocator is
// __libc_malloc), as tests/filter/robustness_test.cpp does. AddressSanitizer owns malloc itself,
// so under it the counter is not installed and the test says it cannot run.
namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace
#if !defined(__SANITIZE_ADDRESS__)
extern "C" void* __libc_malloc(size_t size);
extern "C" void* __libc_calloc(size_t count, size_t size);
extern "C" void* __libc_realloc(void* pointer, size_t size);
extern "C" void* malloc(size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  return __libc_malloc(size);
}
extern "C" void* calloc(size_t count, size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  return __libc_calloc(count, size);
}
extern "C" void* realloc(void* pointer, size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  return __libc_realloc(pointer, size);
}
#endif

namespace fingertrack {
namespace {

void expectNoAllocationPerFrame(bool threaded) {
#if defined(__SANITIZE_ADDRESS__)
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
