#pragma once
// The narrow seam between the V4L2 backend and the kernel: exactly the calls a V4L2 mmap
// streaming client makes. The backend never calls libc for device I/O directly, so tests can put
// a user-space device model (tests/v4l2/device_model.hpp) behind it. Every function follows its
// libc namesake: -1 (or MAP_FAILED) and errno on failure.
#include <poll.h>
#include <sys/types.h>

#include <cstddef>
#include <memory>

namespace fingertrack {

class V4l2Io {
 public:
  virtual ~V4l2Io() = default;
  virtual int open(const char* path, int flags) = 0;
  virtual int close(int fd) = 0;
  virtual int ioctl(int fd, unsigned long request, void* arg) = 0;
  virtual void* mmap(void* addr, std::size_t length, int prot, int flags, int fd, off_t offset) = 0;
  virtual int munmap(void* addr, std::size_t length) = 0;
  virtual int poll(pollfd* fds, nfds_t count, int timeout_ms) = 0;
};

/// The kernel: the libc functions themselves.
std::shared_ptr<V4l2Io> realV4l2Io();

}  // namespace fingertrack
