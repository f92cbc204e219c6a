// grab() in steady state allocates nothing: the whole process's heap allocations are counted
// (glibc's real allocator is __libc_malloc) while the backend streams from the device model,
// which itself allocates nothing per frame. AddressSanitizer owns malloc, so under it the
// counter is not installed and the test says it cannot run.
#include <gtest/gtest.h>

#include <atomic>
#include <cstddef>

#include "device_model.hpp"
#include "fingertrack/v4l2/v4l2_source.hpp"

#include "../support/malloc_counter.hpp"

namespace fingertrack {
namespace {

TEST(V4l2Allocation, GrabAllocatesNothingOnceTheImageHasItsSize) {
#if defined(FT_UNDER_ASAN)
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
