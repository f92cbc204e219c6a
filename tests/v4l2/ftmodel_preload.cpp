// LD_PRELOAD shim: runs an unmodified V4L2 client (v4l2-ctl) against V4l2DeviceModel. Paths
// /dev/video-ftmodel0 … 3 open model devices; every call on their descriptors goes to the model,
// everything else to libc. The model is configured from the environment:
//   FTMODEL_WIDTH, FTMODEL_HEIGHT, FTMODEL_FORMAT (fourcc, e.g. YUYV), FTMODEL_INTERVAL_US,
//   FTMODEL_LINE_PADDING, FTMODEL_GAP=<delivery index>:<frames lost>,
//   FTMODEL_UNPLUG_AFTER=<frames> (unplugs once that many frames were delivered),
//   FTMODEL_PAUSE=<device>:<frames>:<ms> (/dev/video-ftmodel<device> delivers nothing for <ms>
//   once it delivered <frames> frames; the others run on),
//   FTMODEL_SHARED_TRIGGER=1 (every device's frames on the multiples of the interval on
//   CLOCK_MONOTONIC, as on one trigger line),
//   FTMODEL_REPLUG=<device>:<frames>:<ms>:<cycles> (/dev/video-ftmodel<device> is unplugged each
//   time it delivered <frames> frames since it was plugged in, and comes back at the first
//   open() at least <ms> later, <cycles> times; opens before that fail with ENOENT).
#include <dlfcn.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/mman.h>
#include <sys/select.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/types.h>
#include <unistd.h>

#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <mutex>
#include <string>

#include "device_model.hpp"

using fingertrack::test::DeviceModelConfig;
using fingertrack::test::V4l2DeviceModel;

namespace {

constexpr const char* kPathPrefix = "/dev/video-ftmodel";
constexpr int kDeviceCount = 4;

long envNumber(const char* name, long fallback) {
  const char* text = std::getenv(name);
  return text != nullptr && *text != '\0' ? std::strtol(text, nullptr, 10) : fallback;
}

V4l2DeviceModel& model() {
  static V4l2DeviceModel* instance = [] {
    DeviceModelConfig config;
    config.width_px = static_cast<int>(envNumber("FTMODEL_WIDTH", config.width_px));
    config.height_px = static_cast<int>(envNumber("FTMODEL_HEIGHT", config.height_px));
    config.frame_sizes = {{config.width_px, config.height_px}};
    if (const char* format = std::getenv("FTMODEL_FORMAT"); format != nullptr) {
      char code[4] = {' ', ' ', ' ', ' '};
      std::memcpy(code, format, std::min<std::size_t>(4, std::strlen(format)));
      config.pixel_format = v4l2_fourcc(code[0], code[1], code[2], code[3]);
    }
    config.frame_interval_ns = envNumber("FTMODEL_INTERVAL_US", 1000) * 1000;
    config.line_padding_bytes = static_cast<std::uint32_t>(envNumber("FTMODEL_LINE_PADDING", 0));
    config.shared_trigger = envNumber("FTMODEL_SHARED_TRIGGER", 0) != 0;
    if (const char* gap = std::getenv("FTMODEL_GAP"); gap != nullptr) {
      char* rest = nullptr;
      const long index = std::strtol(gap, &rest, 10);
      if (rest != nullptr && *rest == ':') {
        config.sequence_gaps[index] = static_cast<std::uint32_t>(std::strtol(rest + 1, nullptr, 10));
      }
    }
    long paused_device = -1, pause_after = -1, pause_ms = 0;
    if (const char* pause = std::getenv("FTMODEL_PAUSE"); pause != nullptr) {
      char* rest = nullptr;
      paused_device = std::strtol(pause, &rest, 10);
      if (rest != nullptr && *rest == ':') pause_after = std::strtol(rest + 1, &rest, 10);
      if (rest != nullptr && *rest == ':') pause_ms = std::strtol(rest + 1, nullptr, 10);
    }
    // Never freed: descriptors may be closed by atexit handlers after static destructors ran.
    auto* created = new V4l2DeviceModel();
    for (int i = 0; i < kDeviceCount; ++i) {
      DeviceModelConfig device = config;
      if (i == paused_device) {
        device.pause_after_frames = pause_after;
        device.pause_ns = pause_ms * 1'000'000;
      }
      created->addDevice(kPathPrefix + std::to_string(i), device);
    }
    return created;
  }();
  return *instance;
}

void unplugWhenDue() {
  static const long unplug_after = envNumber("FTMODEL_UNPLUG_AFTER", -1);
  if (unplug_after < 0) return;
  const std::string path = std::string(kPathPrefix) + "0";
  if (static_cast<long>(model().delivered(path).size()) >= unplug_after) model().unplug(path);
}

/// FTMODEL_REPLUG's cycle: unplugged after every `frames` delivered, back `absent_ns` later.
struct ReplugCycle {
  std::string path;
  long frames = -1;
  std::int64_t absent_ns = 0;
  long cycles = 0;

  std::mutex mutex;
  long done = 0;
  std::size_t plugged_at_frame = 0;
  bool unplugged = false;
  std::int64_t unplugged_ns = 0;
};

std::int64_t monotonicNs() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<std::int64_t>(now.tv_sec) * 1'000'000'000 + now.tv_nsec;
}

ReplugCycle& replugCycle() {
  static ReplugCycle* cycle = [] {
    auto* created = new ReplugCycle();  // never freed, as the model
    if (const char* text = std::getenv("FTMODEL_REPLUG"); text != nullptr) {
      char* rest = nullptr;
      const long device = std::strtol(text, &rest, 10);
      long fields[3] = {-1, 0, 0};
      for (long& field : fields)
        if (rest != nullptr && *rest == ':') field = std::strtol(rest + 1, &rest, 10);
      created->path = kPathPrefix + std::to_string(device);
      created->frames = fields[0];
      created->absent_ns = fields[1] * 1'000'000;
      created->cycles = fields[2];
    }
    return created;
  }();
  return *cycle;
}

void unplugForCycleWhenDue() {
  ReplugCycle& cycle = replugCycle();
  if (cycle.frames < 0) return;
  std::lock_guard lock(cycle.mutex);
  if (cycle.unplugged || cycle.done >= cycle.cycles) return;
  if (model().deliveredCount(cycle.path) < cycle.plugged_at_frame + static_cast<std::size_t>(cycle.frames)) return;
  model().unplug(cycle.path);
  cycle.unplugged = true;
  cycle.unplugged_ns = monotonicNs();
}

void replugForCycleWhenDue(const char* path) {
  ReplugCycle& cycle = replugCycle();
  if (cycle.frames < 0 || cycle.path != path) return;
  std::lock_guard lock(cycle.mutex);
  if (!cycle.unplugged || monotonicNs() - cycle.unplugged_ns < cycle.absent_ns) return;
  if (!model().replug(cycle.path)) return;
  cycle.unplugged = false;
  ++cycle.done;
  cycle.plugged_at_frame = model().deliveredCount(cycle.path);
}

int openModel(const char* path, int flags) {
  replugForCycleWhenDue(path);
  return model().open(path, flags);
}

bool isModelPath(const char* path) {
  return path != nullptr && std::strncmp(path, kPathPrefix, std::strlen(kPathPrefix)) == 0;
}

bool isModelFd(int fd) { return fd >= 0 && model().ownsFd(fd); }

// Clients check that the node is a character device before they open it.
int statModel(const char* path, struct stat* out) {
  std::memset(out, 0, sizeof *out);
  out->st_mode = S_IFCHR | 0660;
  // Minor numbers past what the kernel's video class hands out, so no sysfs entry matches.
  out->st_rdev = makedev(81, 200 + static_cast<unsigned>(std::strtol(path + std::strlen(kPathPrefix), nullptr, 10)));
  return 0;
}

// v4l2-ctl learns the node type from its sysfs uevent; the model's nodes have one in memory.
constexpr const char* kSysfsPrefix = "/sys/dev/char/81:";
FILE* openModelUevent(const char* path) {
  const long minor = std::strtol(path + std::strlen(kSysfsPrefix), nullptr, 10);
  const std::string text = "MAJOR=81\nMINOR=" + std::to_string(minor) + "\nDEVNAME=video" +
                           std::to_string(minor) + "\n";
  const int fd = memfd_create("ftmodel-uevent", MFD_CLOEXEC);
  if (fd < 0 || pwrite(fd, text.data(), text.size(), 0) != static_cast<ssize_t>(text.size())) {
    return nullptr;
  }
  return fdopen(fd, "r");
}

bool isModelUevent(const char* path) {
  return path != nullptr && std::strncmp(path, kSysfsPrefix, std::strlen(kSysfsPrefix)) == 0 &&
         std::strstr(path, "/uevent") != nullptr;
}

template <typename Function>
Function next(const char* name) {
  return reinterpret_cast<Function>(dlsym(RTLD_NEXT, name));
}

int modeOf(int flags, va_list args) {
  return (flags & O_CREAT) != 0 || (flags & O_TMPFILE) == O_TMPFILE ? va_arg(args, int) : 0;
}

// select() on model descriptors as poll() on them; other descriptors in the sets are not
// supported (v4l2-ctl passes only the device).
int modelSelect(int nfds, fd_set* readfds, fd_set* writefds, fd_set* exceptfds, timeval* timeout) {
  pollfd polled[FD_SETSIZE];
  nfds_t count = 0;
  for (int fd = 0; fd < nfds; ++fd) {
    short events = 0;
    if (readfds != nullptr && FD_ISSET(fd, readfds)) events |= POLLIN;
    if (writefds != nullptr && FD_ISSET(fd, writefds)) events |= POLLOUT;
    if (exceptfds != nullptr && FD_ISSET(fd, exceptfds)) events |= POLLPRI;
    if (events == 0) continue;
    if (!isModelFd(fd)) {
      errno = EINVAL;
      return -1;
    }
    polled[count++] = {fd, events, 0};
  }
  const int timeout_ms =
      timeout == nullptr ? -1 : static_cast<int>(timeout->tv_sec * 1000 + timeout->tv_usec / 1000);
  const int ready = model().poll(polled, count, timeout_ms);
  if (ready < 0) return ready;
  if (readfds != nullptr) FD_ZERO(readfds);
  if (writefds != nullptr) FD_ZERO(writefds);
  if (exceptfds != nullptr) FD_ZERO(exceptfds);
  int bits = 0;
  for (nfds_t i = 0; i < count; ++i) {
    // Kernel select: errors make a descriptor readable and writable.
    const short revents = polled[i].revents;
    if (readfds != nullptr && (revents & (POLLIN | POLLERR | POLLHUP)) && (polled[i].events & POLLIN)) {
      FD_SET(polled[i].fd, readfds);
      ++bits;
    }
    if (writefds != nullptr && (revents & (POLLOUT | POLLERR)) && (polled[i].events & POLLOUT)) {
      FD_SET(polled[i].fd, writefds);
      ++bits;
    }
    if (exceptfds != nullptr && (revents & POLLPRI) && (polled[i].events & POLLPRI)) {
      FD_SET(polled[i].fd, exceptfds);
      ++bits;
    }
  }
  return bits;
}

}  // namespace

extern "C" {

__attribute__((visibility("default"))) int open(const char* path, int flags, ...) {
  va_list args;
  va_start(args, flags);
  const int mode = modeOf(flags, args);
  va_end(args);
  if (isModelPath(path)) return openModel(path, flags);
  return next<int (*)(const char*, int, ...)>("open")(path, flags, mode);
}

__attribute__((visibility("default"))) int open64(const char* path, int flags, ...) {
  va_list args;
  va_start(args, flags);
  const int mode = modeOf(flags, args);
  va_end(args);
  if (isModelPath(path)) return openModel(path, flags);
  return next<int (*)(const char*, int, ...)>("open64")(path, flags, mode);
}

__attribute__((visibility("default"))) int __open_2(const char* path, int flags) {
  if (isModelPath(path)) return openModel(path, flags);
  return next<int (*)(const char*, int)>("__open_2")(path, flags);
}

__attribute__((visibility("default"))) int __open64_2(const char* path, int flags) {
  if (isModelPath(path)) return openModel(path, flags);
  return next<int (*)(const char*, int)>("__open64_2")(path, flags);
}

__attribute__((visibility("default"))) int openat(int dirfd, const char* path, int flags, ...) {
  va_list args;
  va_start(args, flags);
  const int mode = modeOf(flags, args);
  va_end(args);
  if (isModelPath(path)) return openModel(path, flags);
  return next<int (*)(int, const char*, int, ...)>("openat")(dirfd, path, flags, mode);
}

__attribute__((visibility("default"))) int openat64(int dirfd, const char* path, int flags, ...) {
  va_list args;
  va_start(args, flags);
  const int mode = modeOf(flags, args);
  va_end(args);
  if (isModelPath(path)) return openModel(path, flags);
  return next<int (*)(int, const char*, int, ...)>("openat64")(dirfd, path, flags, mode);
}

__attribute__((visibility("default"))) FILE* fopen(const char* path, const char* mode) {
  if (isModelUevent(path)) return openModelUevent(path);
  return next<FILE* (*)(const char*, const char*)>("fopen")(path, mode);
}

__attribute__((visibility("default"))) FILE* fopen64(const char* path, const char* mode) {
  if (isModelUevent(path)) return openModelUevent(path);
  return next<FILE* (*)(const char*, const char*)>("fopen64")(path, mode);
}

__attribute__((visibility("default"))) int stat(const char* path, struct stat* out) {
  if (isModelPath(path)) return statModel(path, out);
  return next<int (*)(const char*, struct stat*)>("stat")(path, out);
}

__attribute__((visibility("default"))) int stat64(const char* path, struct stat64* out) {
  if (isModelPath(path)) return statModel(path, reinterpret_cast<struct stat*>(out));
  return next<int (*)(const char*, struct stat64*)>("stat64")(path, out);
}

__attribute__((visibility("default"))) int lstat(const char* path, struct stat* out) {
  if (isModelPath(path)) return statModel(path, out);
  return next<int (*)(const char*, struct stat*)>("lstat")(path, out);
}

__attribute__((visibility("default"))) int fstatat(int dirfd, const char* path, struct stat* out,
                                                   int flags) {
  if (isModelPath(path)) return statModel(path, out);
  return next<int (*)(int, const char*, struct stat*, int)>("fstatat")(dirfd, path, out, flags);
}

__attribute__((visibility("default"))) int fstat(int fd, struct stat* out) {
  if (isModelFd(fd)) return statModel(kPathPrefix, out);
  return next<int (*)(int, struct stat*)>("fstat")(fd, out);
}

__attribute__((visibility("default"))) int fstat64(int fd, struct stat64* out) {
  if (isModelFd(fd)) return statModel(kPathPrefix, reinterpret_cast<struct stat*>(out));
  return next<int (*)(int, struct stat64*)>("fstat64")(fd, out);
}

__attribute__((visibility("default"))) int close(int fd) {
  if (isModelFd(fd)) return model().close(fd);
  return next<int (*)(int)>("close")(fd);
}

__attribute__((visibility("default"))) int ioctl(int fd, unsigned long request, ...) {
  va_list args;
  va_start(args, request);
  void* arg = va_arg(args, void*);
  va_end(args);
  if (isModelFd(fd)) {
    const int result = model().ioctl(fd, request, arg);
    if (request == VIDIOC_DQBUF && result == 0) {
      unplugWhenDue();
      unplugForCycleWhenDue();
    }
    return result;
  }
  return next<int (*)(int, unsigned long, void*)>("ioctl")(fd, request, arg);
}

__attribute__((visibility("default"))) void* mmap(void* addr, size_t length, int prot, int flags,
                                                  int fd, off_t offset) {
  if (isModelFd(fd)) return model().mmap(addr, length, prot, flags, fd, offset);
  return next<void* (*)(void*, size_t, int, int, int, off_t)>("mmap")(addr, length, prot, flags,
                                                                       fd, offset);
}

__attribute__((visibility("default"))) void* mmap64(void* addr, size_t length, int prot,
                                                    int flags, int fd, off_t offset) {
  return mmap(addr, length, prot, flags, fd, offset);
}

__attribute__((visibility("default"))) int munmap(void* addr, size_t length) {
  // The model unmaps unknown addresses itself, so every munmap may go through it.
  return model().munmap(addr, length);
}

__attribute__((visibility("default"))) int poll(pollfd* fds, nfds_t count, int timeout_ms) {
  for (nfds_t i = 0; i < count; ++i) {
    if (isModelFd(fds[i].fd)) return model().poll(fds, count, timeout_ms);
  }
  return next<int (*)(pollfd*, nfds_t, int)>("poll")(fds, count, timeout_ms);
}

__attribute__((visibility("default"))) int select(int nfds, fd_set* readfds, fd_set* writefds,
                                                  fd_set* exceptfds, timeval* timeout) {
  for (int fd = 0; fd < nfds; ++fd) {
    const bool in_sets = (readfds != nullptr && FD_ISSET(fd, readfds)) ||
                         (writefds != nullptr && FD_ISSET(fd, writefds)) ||
                         (exceptfds != nullptr && FD_ISSET(fd, exceptfds));
    if (in_sets && isModelFd(fd)) return modelSelect(nfds, readfds, writefds, exceptfds, timeout);
  }
  return next<int (*)(int, fd_set*, fd_set*, fd_set*, timeval*)>("select")(nfds, readfds,
                                                                           writefds, exceptfds,
                                                                           timeout);
}

}  // extern "C"
