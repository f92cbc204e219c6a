#pragma once
// A user-space V4L2 capture driver behind the V4l2Io seam. It answers the ioctls a capture
// driver answers, and its buffers are real memory: one memfd per device whose offsets
// VIDIOC_QUERYBUF hands out, so the client's mmap() is the kernel's. The same model runs inside
// v4l2-ctl through the LD_PRELOAD shim (ftmodel_preload.cpp), which proves it talks V4L2 the
// way a real client expects.
#include <linux/videodev2.h>

#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "fingertrack/core/image.hpp"
#include "fingertrack/v4l2/v4l2_io.hpp"

namespace fingertrack::test {

struct DeviceModelConfig {
  /// The format G_FMT reports until a client sets one.
  int width_px = 64;
  int height_px = 48;
  std::uint32_t pixel_format = V4L2_PIX_FMT_GREY;
  /// What VIDIOC_ENUM_FMT lists and S_FMT accepts (anything else becomes the first).
  std::vector<std::uint32_t> formats = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y16, V4L2_PIX_FMT_YUYV};
  /// Discrete frame sizes; S_FMT snaps to the nearest, as drivers do.
  std::vector<std::pair<int, int>> frame_sizes = {{64, 48}, {160, 120}, {320, 240}};
  /// Extra bytes at the end of each line (bytesperline > width · bytes per pixel).
  std::uint32_t line_padding_bytes = 0;
  /// Frame k of a stream is ready frame_interval_ns · (k + 1) after STREAMON.
  std::int64_t frame_interval_ns = 1'000'000;
  /// STREAMON counts from the last multiple of the interval on CLOCK_MONOTONIC instead, so
  /// that every device exposes at the same instants, as cameras on one trigger line do, however
  /// far apart they started (a device that comes back joins the others' phase).
  bool shared_trigger = false;
  /// Timestamps on CLOCK_MONOTONIC (flag TIMESTAMP_MONOTONIC) or on a clock of the device's
  /// own, CLOCK_MONOTONIC + raw_clock_offset_ns (flag TIMESTAMP_UNKNOWN).
  bool monotonic_timestamps = true;
  std::int64_t raw_clock_offset_ns = 0;
  /// V4L2_BUF_FLAG_TSTAMP_SRC_SOE or _EOF.
  std::uint32_t timestamp_source = V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
  /// Before the frame with this delivery index, the sequence skips that many numbers (frames
  /// the "hardware" lost).
  std::map<std::int64_t, std::uint32_t> sequence_gaps;
  /// A stall: once this many frames were delivered, the next one (and every later one) comes
  /// pause_ns late; the sequence goes on without a gap, as a sensor that stopped does. -1: none.
  std::int64_t pause_after_frames = -1;
  std::int64_t pause_ns = 0;
  /// Delivery indices whose buffers come back with V4L2_BUF_FLAG_ERROR and half the bytes.
  std::set<std::int64_t> damaged_frames;
  /// V4L2_CID_EXPOSURE_ABSOLUTE, 100 µs units; without it the control does not exist.
  bool has_exposure_control = true;
  std::int32_t exposure_100us = 40;
  std::uint32_t max_buffers = 8;
  /// G_PARM/S_PARM exist (any interval is taken); without them they are ENOTTY.
  bool has_frame_interval = true;
};

/// One frame as the model delivered it.
struct DeliveredFrame {
  std::uint32_t sequence = 0;
  std::int64_t timestamp_ns = 0;
  std::uint32_t flags = 0;
};

/// The 16-bit test pattern: a gradient background with a bright blob moving with the sequence
/// number; high and low bytes differ everywhere, so a converter taking the wrong byte fails.
std::uint16_t patternValue(std::uint32_t sequence, int x, int y, int width_px, int height_px);
/// The pattern as the raw bytes of one frame in `fourcc` with `bytes_per_line`.
void renderFrame(std::uint32_t sequence, std::uint32_t fourcc, int width_px, int height_px,
                 std::size_t bytes_per_line, std::uint8_t* out);
/// What an 8-bit grey reader must make of any format: the pattern's high byte.
Image expectedGrey(std::uint32_t sequence, int width_px, int height_px);
int modelBytesPerPixel(std::uint32_t fourcc);

class V4l2DeviceModel final : public V4l2Io {
 public:
  V4l2DeviceModel();
  ~V4l2DeviceModel() override;

  /// A device that open(path) finds.
  void addDevice(const std::string& path, const DeviceModelConfig& config);
  /// ENODEV from every ioctl and mmap afterwards, POLLERR | POLLHUP from poll; waiting calls
  /// wake up. Mappings stay valid until munmap, as with a real driver.
  void unplug(const std::string& path);
  /// Plugs an unplugged device in again, as a new device: the power-up format, no buffers,
  /// sequence from 0. False (still unplugged) while a descriptor of the old one is open, as a
  /// kernel keeps the old node until its last close.
  bool replug(const std::string& path);
  /// The frames the device delivered (DQBUF) since it was added.
  std::vector<DeliveredFrame> delivered(const std::string& path) const;
  /// delivered(path).size() without the copy.
  std::size_t deliveredCount(const std::string& path) const;
  /// The frame interval the device runs at now, ns.
  std::int64_t frameIntervalNs(const std::string& path) const;
  /// The format the device is set to now.
  v4l2_pix_format format(const std::string& path) const;
  /// Client mappings of device buffers not yet unmapped, over all devices.
  int liveMappings() const;
  int openFds() const;
  bool ownsFd(int fd) const;

  int open(const char* path, int flags) override;
  int close(int fd) override;
  int ioctl(int fd, unsigned long request, void* arg) override;
  void* mmap(void* addr, std::size_t length, int prot, int flags, int fd, off_t offset) override;
  int munmap(void* addr, std::size_t length) override;
  int poll(pollfd* fds, nfds_t count, int timeout_ms) override;

 private:
  struct Device;
  struct Mapping {
    Device* device = nullptr;
    std::size_t length = 0;
    int generation = 0;
    std::uint32_t index = 0;
  };

  Device* deviceOf(int fd) const;
  Device& deviceAt(const std::string& path) const;
  int handleIoctl(Device& device, int fd, unsigned long request, void* arg,
                  std::unique_lock<std::mutex>& lock);
  int dequeue(Device& device, v4l2_buffer& buffer, bool blocking,
              std::unique_lock<std::mutex>& lock);
  short readiness(const Device& device, std::int64_t now_ns, std::int64_t& due_ns) const;

  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::map<std::string, std::unique_ptr<Device>> devices_;
  std::map<int, Device*> fds_;
  std::map<int, bool> fd_blocking_;
  std::map<void*, Mapping> mappings_;
};

}  // namespace fingertrack::test
