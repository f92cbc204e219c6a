// grab() in steady state allocates nothing: the whole process's heap allocations are counted
// (glibc's real allocator is __libc_malloc) while the backend streams from the device model,
// which itself allocates nothing per frame. AddressSanitizer owns malloc, so under it the
// counter is not installed and the test says it cannot run.
#include <gtest/gtest.h>

#include <atomic>
#include <cstddef>

#include "device_model.hpp"
#include "fingertrack/v4l2/v4l2_source.hpp"

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_allocations{0};
}  // namespace
#if !defined(__SANITIZE_ADDRESS__)
extern "C" void* __libc_malloc(std::size_t size);
extern "C" void* __libc_calloc(std::size_t count, std::size_t size);
extern "C" void* __libc_realloc(void* pointer, std::size_t size);
extern "C" void* malloc(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  return __libc_malloc(size);
}
extern "C" void* calloc(std::size_t count, std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  return __libc_calloc(count, size);
}
extern "C" void* realloc(void* pointer, std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  return __libc_realloc(pointer, size);
}
#endif

namespace fingertrack {
namespace {

TEST(V4l2Allocation, GrabAllocatesNothingOnceTheImageHasItsSize) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "allocation counting replaces malloc, which AddressSanitizer owns; the release "
                  "build runs this test";
#endif
  for (const char* format : {"GREY", "Y16", "YUYV"}) {
    auto model = std::make_shared<test::V4l2DeviceModel>();
    model->addDevice("/dev/video-alloc", test::DeviceModelConfig{});
    V4l2Options options;
    options.pixel_format = format;
    auto source = openV4l2Source({"/dev/video-alloc"}, options, model);
    source->start();
    CameraStream& camera = source->camera(0);
    CameraFrame frame;
    ASSERT_EQ(camera.grab(frame, 5'000'000'000), GrabStatus::kFrame);
    g_allocations = 0;
    g_counting = true;
    int frames = 0;
    for (int k = 0; k < 40; ++k) frames += camera.grab(frame, 5'000'000'000) == GrabStatus::kFrame;
    const CameraStats stats = camera.stats();
    g_counting = false;
    EXPECT_EQ(g_allocations.load(), 0) << format;
    EXPECT_EQ(frames, 40) << format;
    EXPECT_EQ(stats.frames, 41) << format;
    EXPECT_EQ(frame.image.pixels, test::expectedGrey(40, 64, 48).pixels) << format;
  }
}

}  // namespace
}  // namespace fingertrack
