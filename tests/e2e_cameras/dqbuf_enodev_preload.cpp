// LD_PRELOAD shim stacked in front of libftmodel_preload.so: after FTE2E_DQBUF_ENODEV_AFTER
// successful VIDIOC_DQBUFs on a descriptor, every further VIDIOC_DQBUF on it fails with ENODEV,
// which is what a V4L2 client sees of a device unplugged mid-stream. The model's own
// FTMODEL_UNPLUG_AFTER unplugs only /dev/video-ftmodel0; this one unplugs every device, so a
// daemon can lose all its cameras. Any other call goes on to the next library unchanged.
#include <dlfcn.h>
#include <linux/videodev2.h>

#include <atomic>
#include <cerrno>
#include <cstdarg>
#include <cstdlib>

namespace {

constexpr int kMaxFd = 4096;
std::atomic<long> g_dequeued[kMaxFd];

long dequeueLimit() {
  static const long limit = [] {
    const char* text = std::getenv("FTE2E_DQBUF_ENODEV_AFTER");
    return text != nullptr && *text != '\0' ? std::strtol(text, nullptr, 10) : -1L;
  }();
  return limit;
}

}  // namespace

extern "C" __attribute__((visibility("default"))) int ioctl(int fd, unsigned long request, ...) {
  va_list args;
  va_start(args, request);
  void* arg = va_arg(args, void*);
  va_end(args);
  static const auto next = reinterpret_cast<int (*)(int, unsigned long, void*)>(dlsym(RTLD_NEXT, "ioctl"));
  const long limit = dequeueLimit();
  if (request != VIDIOC_DQBUF || limit < 0 || fd < 0 || fd >= kMaxFd) return next(fd, request, arg);
  if (g_dequeued[fd].load() >= limit) {
    errno = ENODEV;
    return -1;
  }
  const int result = next(fd, request, arg);
  if (result == 0) g_dequeued[fd].fetch_add(1);
  return result;
}
