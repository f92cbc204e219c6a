#include "device_model.hpp"

#include <fcntl.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <stdexcept>

namespace fingertrack::test {
namespace {

// The model's own memory calls bypass libc's symbols: inside the LD_PRELOAD shim those are the
// shim's, and the model must reach the kernel.
void* kernelMmap(void* addr, std::size_t length, int prot, int flags, int fd, off_t offset) {
  return reinterpret_cast<void*>(syscall(SYS_mmap, addr, length, prot, flags, fd, offset));
}
int kernelMunmap(void* addr, std::size_t length) {
  return static_cast<int>(syscall(SYS_munmap, addr, length));
}
int kernelClose(int fd) { return static_cast<int>(syscall(SYS_close, fd)); }

std::int64_t monotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::chrono::steady_clock::time_point steadyAt(std::int64_t monotonic_ns) {
  // libstdc++'s steady_clock is CLOCK_MONOTONIC.
  return std::chrono::steady_clock::time_point(std::chrono::nanoseconds(monotonic_ns));
}

int fail(int error) {
  errno = error;
  return -1;
}

void copyName(std::uint8_t* dst, std::size_t size, const char* text) {
  std::memset(dst, 0, size);
  std::strncpy(reinterpret_cast<char*>(dst), text, size - 1);
}

}  // namespace

int modelBytesPerPixel(std::uint32_t fourcc) {
  return fourcc == V4L2_PIX_FMT_GREY ? 1 : 2;
}

std::uint16_t patternValue(std::uint32_t sequence, int x, int y, int width_px, int height_px) {
  const int centre_x = static_cast<int>((sequence * 5u) % static_cast<std::uint32_t>(width_px));
  const int centre_y = height_px / 4 + static_cast<int>((sequence * 3u) % static_cast<std::uint32_t>(
                                                            std::max(1, height_px / 2)));
  const int d2 = (x - centre_x) * (x - centre_x) + (y - centre_y) * (y - centre_y);
  const int high = d2 <= 16 ? 255 - d2 : (x * 3 + y * 2 + static_cast<int>(sequence % 97u)) % 96;
  int low = (x * 29 + y * 13 + static_cast<int>(sequence % 251u) * 7 + 0x35) & 0xff;
  if (low == high) low ^= 0x80;
  return static_cast<std::uint16_t>((high << 8) | low);
}

void renderFrame(std::uint32_t sequence, std::uint32_t fourcc, int width_px, int height_px,
                 std::size_t bytes_per_line, std::uint8_t* out) {
  for (int y = 0; y < height_px; ++y) {
    std::uint8_t* line = out + static_cast<std::size_t>(y) * bytes_per_line;
    const std::size_t pixel_bytes = static_cast<std::size_t>(width_px * modelBytesPerPixel(fourcc));
    std::memset(line + pixel_bytes, 0xee, bytes_per_line - pixel_bytes);
    for (int x = 0; x < width_px; ++x) {
      const std::uint16_t value = patternValue(sequence, x, y, width_px, height_px);
      const auto high = static_cast<std::uint8_t>(value >> 8);
      const auto low = static_cast<std::uint8_t>(value & 0xff);
      if (fourcc == V4L2_PIX_FMT_GREY) {
        line[x] = high;
      } else if (fourcc == V4L2_PIX_FMT_Y16) {
        line[2 * x] = low;
        line[2 * x + 1] = high;
      } else {  // YUYV: chroma that is neither byte of the pattern
        line[2 * x] = high;
        line[2 * x + 1] = static_cast<std::uint8_t>(0x80 + ((x & 1) ? 0x31 : -0x31));
      }
    }
  }
}

Image expectedGrey(std::uint32_t sequence, int width_px, int height_px) {
  Image image(width_px, height_px);
  for (int y = 0; y < height_px; ++y) {
    for (int x = 0; x < width_px; ++x) {
      image.row(y)[x] =
          static_cast<std::uint8_t>(patternValue(sequence, x, y, width_px, height_px) >> 8);
    }
  }
  return image;
}

struct V4l2DeviceModel::Device {
  std::string path;
  DeviceModelConfig config;
  v4l2_pix_format pix{};
  bool unplugged = false;
  std::int32_t exposure_100us = 0;
  std::int64_t interval_ns = 0;

  // The buffer queue, owned by the fd that allocated it.
  int owner_fd = -1;
  int generation = 0;
  int memfd = -1;
  std::uint8_t* memory = nullptr;
  std::size_t memory_bytes = 0;
  std::size_t buffer_stride = 0;
  std::uint32_t buffer_count = 0;
  std::vector<bool> queued;
  std::vector<int> mapped;
  std::vector<std::uint32_t> bytes_used;
  // FIFO of queued buffer indices in a fixed ring, so steady streaming allocates nothing.
  std::vector<std::uint32_t> queue_ring;
  std::size_t queue_head = 0;
  std::size_t queue_size = 0;

  bool streaming = false;
  std::int64_t stream_start_ns = 0;
  std::int64_t stream_frames = 0;
  std::uint32_t next_sequence = 0;
  std::vector<DeliveredFrame> delivered;

  std::int64_t nextDueNs() const {
    const bool paused = config.pause_after_frames >= 0 && stream_frames >= config.pause_after_frames;
    return stream_start_ns + interval_ns * (stream_frames + 1) + (paused ? config.pause_ns : 0);
  }
  std::uint32_t timestampFlags() const {
    return (config.monotonic_timestamps ? V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC
                                        : V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN) |
           config.timestamp_source;
  }

  void adjust(v4l2_pix_format& wanted) const {
    if (std::find(config.formats.begin(), config.formats.end(), wanted.pixelformat) ==
        config.formats.end()) {
      wanted.pixelformat = config.formats.front();
    }
    const auto nearest = std::min_element(
        config.frame_sizes.begin(), config.frame_sizes.end(), [&](const auto& a, const auto& b) {
          auto distance = [&](const std::pair<int, int>& size) {
            return std::abs(size.first - static_cast<int>(wanted.width)) +
                   std::abs(size.second - static_cast<int>(wanted.height));
          };
          return distance(a) < distance(b);
        });
    wanted.width = static_cast<std::uint32_t>(nearest->first);
    wanted.height = static_cast<std::uint32_t>(nearest->second);
    wanted.field = V4L2_FIELD_NONE;
    wanted.bytesperline =
        wanted.width * static_cast<std::uint32_t>(modelBytesPerPixel(wanted.pixelformat)) +
        config.line_padding_bytes;
    wanted.sizeimage = wanted.bytesperline * wanted.height;
    wanted.colorspace = V4L2_COLORSPACE_RAW;
    wanted.priv = 0;
    wanted.flags = 0;
    wanted.ycbcr_enc = 0;
    wanted.quantization = 0;
    wanted.xfer_func = 0;
  }

  // The format the device powers up with.
  void resetFormat() {
    pix = {};
    pix.width = static_cast<std::uint32_t>(config.width_px);
    pix.height = static_cast<std::uint32_t>(config.height_px);
    pix.pixelformat = config.pixel_format;
    // The reported format is what the driver holds, so it holds even an unlisted default.
    adjust(pix);
    pix.pixelformat = config.pixel_format;
    pix.bytesperline = pix.width * static_cast<std::uint32_t>(modelBytesPerPixel(config.pixel_format)) +
                       config.line_padding_bytes;
    pix.sizeimage = pix.bytesperline * pix.height;
  }

  void freeBuffers() {
    if (memory != nullptr) kernelMunmap(memory, memory_bytes);
    if (memfd >= 0) kernelClose(memfd);  // client mappings keep the memory alive
    memory = nullptr;
    memfd = -1;
    buffer_count = 0;
    queued.clear();
    mapped.clear();
    bytes_used.clear();
    clearQueue();
    owner_fd = -1;
    ++generation;
  }

  int allocateBuffers(std::uint32_t count) {
    const auto page = static_cast<std::size_t>(sysconf(_SC_PAGESIZE));
    buffer_stride = (pix.sizeimage + page - 1) / page * page;
    memory_bytes = buffer_stride * count;
    memfd = memfd_create("ftmodel-buffers", MFD_CLOEXEC);
    if (memfd < 0) return -1;
    if (ftruncate(memfd, static_cast<off_t>(memory_bytes)) != 0) return -1;
    void* mapped_memory =
        kernelMmap(nullptr, memory_bytes, PROT_READ | PROT_WRITE, MAP_SHARED, memfd, 0);
    if (mapped_memory == MAP_FAILED) return -1;
    memory = static_cast<std::uint8_t*>(mapped_memory);
    buffer_count = count;
    queued.assign(count, false);
    mapped.assign(count, 0);
    bytes_used.assign(count, 0);
    queue_ring.assign(count, 0);
    clearQueue();
    return 0;
  }

  void clearQueue() {
    queue_head = 0;
    queue_size = 0;
    queued.assign(buffer_count, false);
  }
  void pushQueue(std::uint32_t index) {
    queue_ring[(queue_head + queue_size) % queue_ring.size()] = index;
    ++queue_size;
    queued[index] = true;
  }
  std::uint32_t popQueue() {
    const std::uint32_t index = queue_ring[queue_head];
    queue_head = (queue_head + 1) % queue_ring.size();
    --queue_size;
    queued[index] = false;
    return index;
  }

  void describe(std::uint32_t index, v4l2_buffer& buffer) const {
    buffer.index = index;
    buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buffer.memory = V4L2_MEMORY_MMAP;
    buffer.length = pix.sizeimage;
    buffer.m.offset = static_cast<std::uint32_t>(index * buffer_stride);
    buffer.bytesused = bytes_used[index];
    buffer.field = V4L2_FIELD_NONE;
    buffer.flags = timestampFlags() | (mapped[index] > 0 ? V4L2_BUF_FLAG_MAPPED : 0u) |
                   (queued[index] ? V4L2_BUF_FLAG_QUEUED : 0u);
  }
};

V4l2DeviceModel::V4l2DeviceModel() = default;

V4l2DeviceModel::~V4l2DeviceModel() {
  for (auto& [path, device] : devices_) device->freeBuffers();
  for (auto& [fd, device] : fds_) kernelClose(fd);
}

void V4l2DeviceModel::addDevice(const std::string& path, const DeviceModelConfig& config) {
  if (config.formats.empty() || config.frame_sizes.empty()) {
    throw std::invalid_argument("device model needs at least one format and one frame size");
  }
  auto device = std::make_unique<Device>();
  device->path = path;
  device->config = config;
  device->exposure_100us = config.exposure_100us;
  device->interval_ns = config.frame_interval_ns;
  device->delivered.reserve(1 << 16);  // recording frames allocates nothing while streaming
  device->resetFormat();
  std::lock_guard lock(mutex_);
  devices_[path] = std::move(device);
}

V4l2DeviceModel::Device& V4l2DeviceModel::deviceAt(const std::string& path) const {
  auto it = devices_.find(path);
  if (it == devices_.end()) throw std::invalid_argument("no model device " + path);
  return *it->second;
}

void V4l2DeviceModel::unplug(const std::string& path) {
  std::lock_guard lock(mutex_);
  Device& device = deviceAt(path);
  device.unplugged = true;
  device.streaming = false;
  changed_.notify_all();
}

bool V4l2DeviceModel::replug(const std::string& path) {
  std::lock_guard lock(mutex_);
  Device& device = deviceAt(path);
  if (!device.unplugged) return true;
  for (const auto& [fd, owner] : fds_)
    if (owner == &device) return false;
  device.unplugged = false;
  device.streaming = false;
  device.freeBuffers();
  device.resetFormat();
  device.exposure_100us = device.config.exposure_100us;
  device.interval_ns = device.config.frame_interval_ns;
  device.next_sequence = 0;
  return true;
}

std::size_t V4l2DeviceModel::deliveredCount(const std::string& path) const {
  std::lock_guard lock(mutex_);
  return deviceAt(path).delivered.size();
}

std::vector<DeliveredFrame> V4l2DeviceModel::delivered(const std::string& path) const {
  std::lock_guard lock(mutex_);
  return deviceAt(path).delivered;
}

std::int64_t V4l2DeviceModel::frameIntervalNs(const std::string& path) const {
  std::lock_guard lock(mutex_);
  return deviceAt(path).interval_ns;
}

v4l2_pix_format V4l2DeviceModel::format(const std::string& path) const {
  std::lock_guard lock(mutex_);
  return deviceAt(path).pix;
}

int V4l2DeviceModel::liveMappings() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(mappings_.size());
}

int V4l2DeviceModel::openFds() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(fds_.size());
}

bool V4l2DeviceModel::ownsFd(int fd) const {
  std::lock_guard lock(mutex_);
  return fds_.count(fd) != 0;
}

V4l2DeviceModel::Device* V4l2DeviceModel::deviceOf(int fd) const {
  auto it = fds_.find(fd);
  return it == fds_.end() ? nullptr : it->second;
}

int V4l2DeviceModel::open(const char* path, int flags) {
  std::lock_guard lock(mutex_);
  auto it = devices_.find(path);
  if (it == devices_.end() || it->second->unplugged) return fail(ENOENT);
  // A real descriptor, so the number is unique in the process and select() can see it.
  const int fd = eventfd(0, EFD_CLOEXEC);
  if (fd < 0) return -1;
  fds_[fd] = it->second.get();
  fd_blocking_[fd] = (flags & O_NONBLOCK) == 0;
  return fd;
}

int V4l2DeviceModel::close(int fd) {
  std::lock_guard lock(mutex_);
  Device* device = deviceOf(fd);
  if (device == nullptr) return fail(EBADF);
  if (device->owner_fd == fd) {
    device->streaming = false;
    device->freeBuffers();
    changed_.notify_all();
  }
  fds_.erase(fd);
  fd_blocking_.erase(fd);
  return kernelClose(fd);
}

int V4l2DeviceModel::ioctl(int fd, unsigned long request, void* arg) {
  std::unique_lock lock(mutex_);
  Device* device = deviceOf(fd);
  if (device == nullptr) return fail(EBADF);
  if (device->unplugged) return fail(ENODEV);
  return handleIoctl(*device, fd, request, arg, lock);
}

int V4l2DeviceModel::handleIoctl(Device& device, int fd, unsigned long request, void* arg,
                                 std::unique_lock<std::mutex>& lock) {
  const bool owner_or_free = device.owner_fd < 0 || device.owner_fd == fd;
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto& cap = *static_cast<v4l2_capability*>(arg);
      cap = v4l2_capability{};
      copyName(cap.driver, sizeof cap.driver, "ftmodel");
      copyName(cap.card, sizeof cap.card, "fingertrack device model");
      copyName(cap.bus_info, sizeof cap.bus_info, ("platform:" + device.path).c_str());
      cap.version = (6u << 16) | (1u << 8);
      cap.device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      cap.capabilities = cap.device_caps | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto& desc = *static_cast<v4l2_fmtdesc*>(arg);
      if (desc.type != V4L2_BUF_TYPE_VIDEO_CAPTURE || desc.index >= device.config.formats.size()) {
        return fail(EINVAL);
      }
      const std::uint32_t index = desc.index;
      desc = v4l2_fmtdesc{};
      desc.index = index;
      desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      desc.pixelformat = device.config.formats[index];
      const char* name = desc.pixelformat == V4L2_PIX_FMT_GREY  ? "8-bit Greyscale"
                         : desc.pixelformat == V4L2_PIX_FMT_Y16 ? "16-bit Greyscale"
                                                                : "YUYV 4:2:2";
      copyName(desc.description, sizeof desc.description, name);
      return 0;
    }
    case VIDIOC_G_FMT:
    case VIDIOC_S_FMT:
    case VIDIOC_TRY_FMT: {
      auto& format = *static_cast<v4l2_format*>(arg);
      if (format.type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      if (request == VIDIOC_G_FMT) {
        format.fmt.pix = device.pix;
        return 0;
      }
      if (request == VIDIOC_S_FMT && (device.buffer_count > 0 || !owner_or_free)) {
        return fail(EBUSY);
      }
      device.adjust(format.fmt.pix);
      if (request == VIDIOC_S_FMT) device.pix = format.fmt.pix;
      return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto& size = *static_cast<v4l2_frmsizeenum*>(arg);
      const auto& formats = device.config.formats;
      if (std::find(formats.begin(), formats.end(), size.pixel_format) == formats.end() ||
          size.index >= device.config.frame_sizes.size()) {
        return fail(EINVAL);
      }
      size.type = V4L2_FRMSIZE_TYPE_DISCRETE;
      size.discrete.width = static_cast<std::uint32_t>(device.config.frame_sizes[size.index].first);
      size.discrete.height =
          static_cast<std::uint32_t>(device.config.frame_sizes[size.index].second);
      return 0;
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
      auto& interval = *static_cast<v4l2_frmivalenum*>(arg);
      if (interval.index != 0) return fail(EINVAL);
      interval.type = V4L2_FRMIVAL_TYPE_DISCRETE;
      interval.discrete.numerator = static_cast<std::uint32_t>(device.interval_ns / 1000);
      interval.discrete.denominator = 1'000'000;
      return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      auto& parm = *static_cast<v4l2_streamparm*>(arg);
      if (!device.config.has_frame_interval) return fail(ENOTTY);
      if (parm.type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return fail(EINVAL);
      const v4l2_fract wanted = parm.parm.capture.timeperframe;
      if (request == VIDIOC_S_PARM && wanted.numerator > 0 && wanted.denominator > 0) {
        device.interval_ns = static_cast<std::int64_t>(wanted.numerator) * 1'000'000'000 /
                             static_cast<std::int64_t>(wanted.denominator);
      }
      parm.parm.capture = v4l2_captureparm{};
      parm.parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      parm.parm.capture.timeperframe.numerator = static_cast<std::uint32_t>(device.interval_ns / 1000);
      parm.parm.capture.timeperframe.denominator = 1'000'000;
      return 0;
    }
    case VIDIOC_ENUMINPUT: {
      auto& input = *static_cast<v4l2_input*>(arg);
      if (input.index != 0) return fail(EINVAL);
      input = v4l2_input{};
      copyName(input.name, sizeof input.name, "Camera");
      input.type = V4L2_INPUT_TYPE_CAMERA;
      return 0;
    }
    case VIDIOC_G_INPUT: *static_cast<int*>(arg) = 0; return 0;
    case VIDIOC_S_INPUT: return *static_cast<int*>(arg) == 0 ? 0 : fail(EINVAL);
    case VIDIOC_G_CTRL:
    case VIDIOC_S_CTRL: {
      auto& control = *static_cast<v4l2_control*>(arg);
      if (!device.config.has_exposure_control) return fail(EINVAL);
      if (control.id == V4L2_CID_EXPOSURE_AUTO) {
        if (request == VIDIOC_G_CTRL) control.value = V4L2_EXPOSURE_MANUAL;
        return request == VIDIOC_G_CTRL || control.value == V4L2_EXPOSURE_MANUAL ? 0 : fail(EINVAL);
      }
      if (control.id != V4L2_CID_EXPOSURE_ABSOLUTE) return fail(EINVAL);
      if (request == VIDIOC_S_CTRL) device.exposure_100us = std::clamp(control.value, 1, 10000);
      control.value = device.exposure_100us;
      return 0;
    }
    case VIDIOC_QUERYCTRL:
    case VIDIOC_QUERY_EXT_CTRL:
    case VIDIOC_G_EXT_CTRLS:
    case VIDIOC_S_EXT_CTRLS:
    case VIDIOC_TRY_EXT_CTRLS:
      return fail(EINVAL);
    case VIDIOC_REQBUFS: {
      auto& request_buffers = *static_cast<v4l2_requestbuffers*>(arg);
      if (request_buffers.type != V4L2_BUF_TYPE_VIDEO_CAPTURE ||
          request_buffers.memory != V4L2_MEMORY_MMAP) {
        return fail(EINVAL);
      }
      if (!owner_or_free || device.streaming) return fail(EBUSY);
      if (std::any_of(device.mapped.begin(), device.mapped.end(), [](int n) { return n > 0; })) {
        return fail(EBUSY);  // vb2: memory in use, cannot free
      }
      device.freeBuffers();
      request_buffers.capabilities = V4L2_BUF_CAP_SUPPORTS_MMAP;
      if (request_buffers.count == 0) return 0;
      request_buffers.count = std::min(request_buffers.count, device.config.max_buffers);
      if (device.allocateBuffers(request_buffers.count) != 0) return -1;
      device.owner_fd = fd;
      return 0;
    }
    case VIDIOC_QUERYBUF:
    case VIDIOC_QBUF: {
      auto& buffer = *static_cast<v4l2_buffer*>(arg);
      if (buffer.type != V4L2_BUF_TYPE_VIDEO_CAPTURE || buffer.memory != V4L2_MEMORY_MMAP ||
          buffer.index >= device.buffer_count || !owner_or_free) {
        return fail(EINVAL);
      }
      if (request == VIDIOC_QBUF) {
        if (device.queued[buffer.index]) return fail(EINVAL);
        device.pushQueue(buffer.index);
        changed_.notify_all();
      }
      device.describe(buffer.index, buffer);
      return 0;
    }
    case VIDIOC_DQBUF: {
      auto& buffer = *static_cast<v4l2_buffer*>(arg);
      if (buffer.type != V4L2_BUF_TYPE_VIDEO_CAPTURE || buffer.memory != V4L2_MEMORY_MMAP ||
          !owner_or_free) {
        return fail(EINVAL);
      }
      return dequeue(device, buffer, fd_blocking_[fd], lock);
    }
    case VIDIOC_STREAMON:
    case VIDIOC_STREAMOFF: {
      if (*static_cast<int*>(arg) != V4L2_BUF_TYPE_VIDEO_CAPTURE || !owner_or_free) {
        return fail(EINVAL);
      }
      if (request == VIDIOC_STREAMOFF) {
        device.streaming = false;
        device.clearQueue();
      } else if (!device.streaming) {
        if (device.buffer_count == 0) return fail(EINVAL);
        device.streaming = true;
        device.stream_start_ns = monotonicNs();
        if (device.config.shared_trigger) device.stream_start_ns -= device.stream_start_ns % device.interval_ns;
        device.stream_frames = 0;
        device.next_sequence = 0;
      }
      changed_.notify_all();
      return 0;
    }
    default:
      return fail(ENOTTY);
  }
}

int V4l2DeviceModel::dequeue(Device& device, v4l2_buffer& buffer, bool blocking,
                             std::unique_lock<std::mutex>& lock) {
  for (;;) {
    if (device.unplugged) return fail(ENODEV);
    if (!device.streaming) return fail(EINVAL);
    const std::int64_t now = monotonicNs();
    const std::int64_t due = device.nextDueNs();
    if (device.queue_size > 0 && now >= due) break;
    if (!blocking) return fail(EAGAIN);
    if (device.queue_size == 0) {
      changed_.wait(lock);
    } else {
      changed_.wait_until(lock, steadyAt(due));
    }
  }
  const std::uint32_t index = device.popQueue();

  auto gap = device.config.sequence_gaps.find(device.stream_frames);
  if (gap != device.config.sequence_gaps.end()) device.next_sequence += gap->second;
  const std::uint32_t sequence = device.next_sequence++;
  const std::int64_t end_ns = device.nextDueNs();
  const bool damaged = device.config.damaged_frames.count(device.stream_frames) != 0;
  ++device.stream_frames;
  renderFrame(sequence, device.pix.pixelformat, static_cast<int>(device.pix.width),
              static_cast<int>(device.pix.height), device.pix.bytesperline,
              device.memory + index * device.buffer_stride);
  device.bytes_used[index] = device.pix.sizeimage;

  // Start of frame one interval before it is complete; the device clock is offset if raw.
  std::int64_t stamp_ns =
      device.config.timestamp_source == V4L2_BUF_FLAG_TSTAMP_SRC_SOE ? end_ns - device.interval_ns
                                                                      : end_ns;
  if (!device.config.monotonic_timestamps) stamp_ns += device.config.raw_clock_offset_ns;
  if (damaged) device.bytes_used[index] = device.pix.sizeimage / 2;
  device.describe(index, buffer);
  if (damaged) buffer.flags |= V4L2_BUF_FLAG_ERROR;
  buffer.sequence = sequence;
  buffer.timestamp.tv_sec = stamp_ns / 1'000'000'000;
  buffer.timestamp.tv_usec = (stamp_ns % 1'000'000'000) / 1000;
  device.delivered.push_back(
      {sequence,
       static_cast<std::int64_t>(buffer.timestamp.tv_sec) * 1'000'000'000 +
           static_cast<std::int64_t>(buffer.timestamp.tv_usec) * 1000,
       buffer.flags});
  return 0;
}

void* V4l2DeviceModel::mmap(void* addr, std::size_t length, int prot, int flags, int fd,
                            off_t offset) {
  std::lock_guard lock(mutex_);
  Device* device = deviceOf(fd);
  if (device == nullptr) {
    errno = EBADF;
    return MAP_FAILED;
  }
  if (device->unplugged) {
    errno = ENODEV;
    return MAP_FAILED;
  }
  const auto index = device->buffer_stride == 0
                         ? device->buffer_count
                         : static_cast<std::uint32_t>(static_cast<std::size_t>(offset) /
                                                      device->buffer_stride);
  if (index >= device->buffer_count || offset < 0 ||
      static_cast<std::size_t>(offset) != index * device->buffer_stride ||
      length > device->buffer_stride || (flags & MAP_SHARED) == 0) {
    errno = EINVAL;
    return MAP_FAILED;
  }
  void* mapped = kernelMmap(addr, length, prot, flags, device->memfd, offset);
  if (mapped == MAP_FAILED) return MAP_FAILED;
  ++device->mapped[index];
  mappings_[mapped] = {device, length, device->generation, index};
  return mapped;
}

int V4l2DeviceModel::munmap(void* addr, std::size_t length) {
  std::lock_guard lock(mutex_);
  auto it = mappings_.find(addr);
  if (it != mappings_.end()) {
    Device& device = *it->second.device;
    if (it->second.generation == device.generation) --device.mapped[it->second.index];
    mappings_.erase(it);
  }
  return kernelMunmap(addr, length);
}

short V4l2DeviceModel::readiness(const Device& device, std::int64_t now_ns,
                                 std::int64_t& due_ns) const {
  if (device.unplugged) return POLLERR | POLLHUP;
  // vb2: nothing to wait for without a stream and a queued buffer; a stream waits for buffers.
  if (!device.streaming) return device.queue_size == 0 ? POLLERR : 0;
  if (device.queue_size == 0) return 0;
  due_ns = std::min(due_ns, device.nextDueNs());
  return now_ns >= device.nextDueNs() ? static_cast<short>(POLLIN | POLLRDNORM) : 0;
}

int V4l2DeviceModel::poll(pollfd* fds, nfds_t count, int timeout_ms) {
  std::unique_lock lock(mutex_);
  const std::int64_t deadline_ns =
      timeout_ms < 0 ? INT64_MAX : monotonicNs() + std::int64_t{timeout_ms} * 1'000'000;
  for (;;) {
    const std::int64_t now = monotonicNs();
    std::int64_t wake_ns = deadline_ns;
    int ready = 0;
    for (nfds_t i = 0; i < count; ++i) {
      const Device* device = deviceOf(fds[i].fd);
      fds[i].revents = device == nullptr
                           ? static_cast<short>(POLLNVAL)
                           : static_cast<short>(readiness(*device, now, wake_ns) &
                                                (fds[i].events | POLLERR | POLLHUP | POLLNVAL));
      if (fds[i].revents != 0) ++ready;
    }
    if (ready > 0 || now >= deadline_ns) return ready;
    if (wake_ns == INT64_MAX) {
      changed_.wait(lock);
    } else {
      changed_.wait_until(lock, steadyAt(wake_ns));
    }
  }
}

}  // namespace fingertrack::test
