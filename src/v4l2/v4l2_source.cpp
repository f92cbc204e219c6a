#include "fingertrack/v4l2/v4l2_source.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/mman.h>

#include <algorithm>
#include <cmath>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <mutex>
#include <utility>

#include "fingertrack/core/input_error.hpp"
#include "grey_conversion.hpp"

namespace fingertrack {
namespace {

constexpr std::uint32_t kPreferredFormats[] = {V4L2_PIX_FMT_GREY, V4L2_PIX_FMT_Y16,
                                                V4L2_PIX_FMT_YUYV};
// grab() waits in slices so stop() from another thread never waits longer than one slice.
constexpr TimeNs kPollSliceNs = 20'000'000;

int retryIoctl(V4l2Io& io, int fd, unsigned long request, void* arg) {
  int result = 0;
  do {
    result = io.ioctl(fd, request, arg);
  } while (result == -1 && errno == EINTR);
  return result;
}

bool readable(std::uint32_t fourcc) {
  return std::find(std::begin(kPreferredFormats), std::end(kPreferredFormats), fourcc) !=
         std::end(kPreferredFormats);
}

std::string joinFourccs(const std::vector<std::uint32_t>& fourccs) {
  std::string text;
  for (std::uint32_t fourcc : fourccs) text += (text.empty() ? "" : ", ") + fourccName(fourcc);
  return text.empty() ? "no format" : text;
}

struct MappedBuffer {
  void* data = MAP_FAILED;
  std::size_t length = 0;
};

class V4l2Stream final : public CameraStream {
 public:
  V4l2Stream(CameraIndex index, std::string path, std::string spec, const V4l2Options& options,
             std::shared_ptr<V4l2Io> io)
      : index_(index), path_(std::move(path)), spec_(std::move(spec)), options_(options),
        io_(std::move(io)) {}
  ~V4l2Stream() override { stop(); }

  void start() {
    std::lock_guard lock(mutex_);
    if (fd_ >= 0) return;
    stop_requested_ = false;
    try {
      setUp();
    } catch (...) {
      release();
      throw;
    }
  }

  bool reconnect() noexcept override {
    std::lock_guard lock(mutex_);
    release();
    if (stop_requested_) return false;
    try {
      setUp();
    } catch (...) {
      // Absent (ENOENT), or back but not ready yet: the caller tries again later.
      release();
      return false;
    }
    resumed_ = true;
    sequences_.resume();
    return true;
  }

  void stop() noexcept {
    stop_requested_ = true;
    std::lock_guard lock(mutex_);
    release();
  }

  GrabStatus grab(CameraFrame& frame, TimeNs timeout_ns) noexcept override {
    std::lock_guard lock(mutex_);
    if (fd_ < 0) return GrabStatus::kDeviceLost;
    // Without a queued buffer the driver has nowhere to put a frame; it would wait forever.
    if (buffers_queued_ == 0) return lose();
    const TimeNs deadline = monotonicNowNs() + std::max<TimeNs>(timeout_ns, 0);
    while (!stop_requested_) {
      const TimeNs wait_ns = std::clamp<TimeNs>(deadline - monotonicNowNs(), 0, kPollSliceNs);
      pollfd device{fd_, POLLIN, 0};
      const int ready = io_->poll(&device, 1, static_cast<int>((wait_ns + 999'999) / 1'000'000));
      if (ready < 0 && errno != EINTR) return lose();
      if ((device.revents & (POLLERR | POLLHUP | POLLNVAL)) != 0) return lose();
      if (ready > 0 && (device.revents & POLLIN) != 0) {
        v4l2_buffer buffer{};
        buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        buffer.memory = V4L2_MEMORY_MMAP;
        if (retryIoctl(*io_, fd_, VIDIOC_DQBUF, &buffer) == 0) {
          --buffers_queued_;
          if (deliver(buffer, frame)) return GrabStatus::kFrame;
          if (buffers_queued_ == 0) return lose();
        } else if (errno == EIO) {
          // The driver lost this buffer's contents; the stream goes on.
          incomplete_.fetch_add(1, std::memory_order_relaxed);
        } else if (errno != EAGAIN) {
          return lose();
        }
      }
      if (monotonicNowNs() >= deadline) break;
    }
    return GrabStatus::kTimeout;
  }

  CameraStats stats() const noexcept override {
    CameraStats stats;
    stats.frames = frames_.load(std::memory_order_relaxed);
    stats.dropped = dropped_.load(std::memory_order_relaxed);
    stats.incomplete = incomplete_.load(std::memory_order_relaxed);
    return stats;
  }

  std::string name() const override { return "v4l2:" + path_; }

 private:
  [[noreturn]] void refuse(const std::string& key, const std::string& value,
                           const std::string& rule) const {
    throw InputError(spec_, key, value, path_ + ": " + rule);
  }
  [[noreturn]] void refuseDevice(const std::string& what) const {
    refuse("device", path_, what + ": " + std::strerror(errno));
  }

  // Everything start() does to the device, and reconnect() again.
  void setUp() {
    open();
    negotiateFormat();
    setUpExposure();
    setUpFrameRate();
    mapBuffers();
    startStreaming();
  }

  void open() {
    fd_ = io_->open(path_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) {
      refuse("device", path_, std::string("cannot be opened: ") + std::strerror(errno));
    }
    v4l2_capability capability{};
    if (retryIoctl(*io_, fd_, VIDIOC_QUERYCAP, &capability) != 0) {
      refuseDevice("is not a V4L2 device (VIDIOC_QUERYCAP)");
    }
    const std::uint32_t caps = (capability.capabilities & V4L2_CAP_DEVICE_CAPS) != 0
                                   ? capability.device_caps
                                   : capability.capabilities;
    if ((caps & V4L2_CAP_VIDEO_CAPTURE) == 0 || (caps & V4L2_CAP_STREAMING) == 0) {
      refuse("device", path_, "is not a single-planar video capture device with streaming I/O");
    }
  }

  std::vector<std::uint32_t> offeredFormats() {
    std::vector<std::uint32_t> offered;
    for (std::uint32_t index = 0;; ++index) {
      v4l2_fmtdesc description{};
      description.index = index;
      description.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (retryIoctl(*io_, fd_, VIDIOC_ENUM_FMT, &description) != 0) break;
      offered.push_back(description.pixelformat);
    }
    return offered;
  }

  void negotiateFormat() {
    v4l2_format format{};
    format.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (retryIoctl(*io_, fd_, VIDIOC_G_FMT, &format) != 0) refuseDevice("VIDIOC_G_FMT");
    const std::uint32_t current = format.fmt.pix.pixelformat;
    const bool size_requested = options_.width_px > 0 && options_.height_px > 0;

    std::uint32_t wanted = current;
    if (!options_.pixel_format.empty()) {
      wanted = *v4l2PixelFormat(options_.pixel_format);  // validate() checked it parses
    } else if (!readable(current)) {
      const std::vector<std::uint32_t> offered = offeredFormats();
      const auto* best = std::find_first_of(std::begin(kPreferredFormats),
                                            std::end(kPreferredFormats), offered.begin(),
                                            offered.end());
      if (best == std::end(kPreferredFormats)) {
        refuse("pixel_format", fourccName(current),
               "offers " + joinFourccs(offered) + "; the backend reads GREY, Y16, YUYV");
      }
      wanted = *best;
    }

    if (wanted != current || size_requested) {
      format.fmt.pix.pixelformat = wanted;
      if (size_requested) {
        format.fmt.pix.width = static_cast<std::uint32_t>(options_.width_px);
        format.fmt.pix.height = static_cast<std::uint32_t>(options_.height_px);
      }
      format.fmt.pix.field = V4L2_FIELD_NONE;
      format.fmt.pix.bytesperline = 0;
      format.fmt.pix.sizeimage = 0;
      if (retryIoctl(*io_, fd_, VIDIOC_S_FMT, &format) != 0) {
        if (errno == EBUSY) refuseDevice("is streaming to another process (VIDIOC_S_FMT)");
        refuse("pixel_format", fourccName(wanted),
               std::string("VIDIOC_S_FMT failed: ") + std::strerror(errno));
      }
      if (format.fmt.pix.pixelformat != wanted) {
        refuse("pixel_format", fourccName(wanted),
               "answered " + fourccName(format.fmt.pix.pixelformat) + "; it offers " +
                   joinFourccs(offeredFormats()));
      }
      const std::string offered_size = std::to_string(format.fmt.pix.width) + "x" +
                                       std::to_string(format.fmt.pix.height);
      if (size_requested && static_cast<int>(format.fmt.pix.width) != options_.width_px) {
        refuse("width_px", std::to_string(options_.width_px), "offers " + offered_size);
      }
      if (size_requested && static_cast<int>(format.fmt.pix.height) != options_.height_px) {
        refuse("height_px", std::to_string(options_.height_px), "offers " + offered_size);
      }
    }

    if (format.fmt.pix.field != V4L2_FIELD_NONE && format.fmt.pix.field != V4L2_FIELD_ANY) {
      refuse("field", std::to_string(format.fmt.pix.field), "interlaced video is not read");
    }
    pixel_format_ = format.fmt.pix.pixelformat;
    width_px_ = static_cast<int>(format.fmt.pix.width);
    height_px_ = static_cast<int>(format.fmt.pix.height);
    const std::size_t packed_line =
        static_cast<std::size_t>(width_px_) * static_cast<std::size_t>(v4l2::bytesPerPixel(pixel_format_));
    if (width_px_ <= 0 || height_px_ <= 0) {
      refuse("width_px", std::to_string(width_px_), "reports an empty frame");
    }
    bytes_per_line_ = std::max<std::size_t>(format.fmt.pix.bytesperline, packed_line);
    // The last line needs no padding, so a frame is complete with this many bytes.
    frame_bytes_ = bytes_per_line_ * static_cast<std::size_t>(height_px_ - 1) + packed_line;
  }

  void setUpExposure() {
    if (options_.exposure_us > 0) {
      // UVC cameras take an absolute exposure only in manual mode; others have no such control.
      v4l2_control manual{V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL};
      retryIoctl(*io_, fd_, VIDIOC_S_CTRL, &manual);
      v4l2_control exposure{V4L2_CID_EXPOSURE_ABSOLUTE, std::max(1, (options_.exposure_us + 50) / 100)};
      if (retryIoctl(*io_, fd_, VIDIOC_S_CTRL, &exposure) != 0) {
        refuse("exposure_us", std::to_string(options_.exposure_us),
               std::string("V4L2_CID_EXPOSURE_ABSOLUTE refused: ") + std::strerror(errno));
      }
    }
    v4l2_control exposure{V4L2_CID_EXPOSURE_ABSOLUTE, 0};
    half_exposure_ns_ = retryIoctl(*io_, fd_, VIDIOC_G_CTRL, &exposure) == 0 && exposure.value > 0
                            ? static_cast<TimeNs>(exposure.value) * 100'000 / 2
                            : 0;
  }

  void setUpFrameRate() {
    if (options_.frame_rate_hz <= 0.0) return;
    const std::string requested = formatValue(options_.frame_rate_hz);
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    // Time per frame as a fraction in µs, exact enough for any camera rate.
    parm.parm.capture.timeperframe = {1'000'000, static_cast<std::uint32_t>(
                                                     std::lround(options_.frame_rate_hz * 1e6))};
    if (retryIoctl(*io_, fd_, VIDIOC_S_PARM, &parm) != 0 ||
        (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME) == 0) {
      refuse("frame_rate_hz", requested, "cannot set its frame interval (VIDIOC_S_PARM)");
    }
    const v4l2_fract answer = parm.parm.capture.timeperframe;
    const double rate_hz = answer.numerator == 0 ? 0.0
                                                 : static_cast<double>(answer.denominator) /
                                                       static_cast<double>(answer.numerator);
    if (std::abs(rate_hz - options_.frame_rate_hz) > 0.01 * options_.frame_rate_hz) {
      refuse("frame_rate_hz", requested, "offers " + formatValue(rate_hz) + " Hz");
    }
  }

  void mapBuffers() {
    v4l2_requestbuffers request{};
    request.count = static_cast<std::uint32_t>(options_.buffer_count);
    request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    request.memory = V4L2_MEMORY_MMAP;
    if (retryIoctl(*io_, fd_, VIDIOC_REQBUFS, &request) != 0) {
      refuseDevice("no mmap streaming (VIDIOC_REQBUFS)");
    }
    buffers_requested_ = true;
    if (request.count < 2) {
      refuse("buffer_count", std::to_string(options_.buffer_count),
             "granted " + std::to_string(request.count) + " buffers, at least 2 are needed");
    }
    buffers_.reserve(request.count);
    for (std::uint32_t index = 0; index < request.count; ++index) {
      v4l2_buffer buffer{};
      buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buffer.memory = V4L2_MEMORY_MMAP;
      buffer.index = index;
      if (retryIoctl(*io_, fd_, VIDIOC_QUERYBUF, &buffer) != 0) refuseDevice("VIDIOC_QUERYBUF");
      if (buffer.length < frame_bytes_) {
        refuse("device", path_, "buffer of " + std::to_string(buffer.length) +
                                    " bytes cannot hold a frame of " +
                                    std::to_string(frame_bytes_));
      }
      MappedBuffer mapped;
      mapped.length = buffer.length;
      mapped.data = io_->mmap(nullptr, buffer.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_,
                              static_cast<off_t>(buffer.m.offset));
      if (mapped.data == MAP_FAILED) refuseDevice("mmap of a buffer");
      buffers_.push_back(mapped);
    }
  }

  void startStreaming() {
    for (std::uint32_t index = 0; index < buffers_.size(); ++index) {
      v4l2_buffer buffer{};
      buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buffer.memory = V4L2_MEMORY_MMAP;
      buffer.index = index;
      if (retryIoctl(*io_, fd_, VIDIOC_QBUF, &buffer) != 0) refuseDevice("VIDIOC_QBUF");
    }
    int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (retryIoctl(*io_, fd_, VIDIOC_STREAMON, &type) != 0) refuseDevice("VIDIOC_STREAMON");
    streaming_ = true;
    buffers_queued_ = static_cast<int>(buffers_.size());
    have_sequence_ = false;
    pending_dropped_ = 0;
  }

  // Fills `frame` from a dequeued buffer and gives the buffer back; false for a damaged one.
  bool deliver(const v4l2_buffer& buffer, CameraFrame& frame) noexcept {
    const TimeNs arrival_ns = monotonicNowNs();
    if (buffer.index >= buffers_.size()) {
      incomplete_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    const std::int64_t dropped = countSequence(buffer.sequence);
    const bool damaged = (buffer.flags & V4L2_BUF_FLAG_ERROR) != 0 || buffer.bytesused < frame_bytes_;
    if (!damaged) {
      v4l2::convertToGrey(pixel_format_, static_cast<const std::uint8_t*>(buffers_[buffer.index].data),
                          bytes_per_line_, width_px_, height_px_, frame.image);
    }
    requeue(buffer.index);
    if (damaged) {
      incomplete_.fetch_add(1, std::memory_order_relaxed);
      pending_dropped_ += dropped;
      return false;
    }
    const std::int64_t device_ns = static_cast<std::int64_t>(buffer.timestamp.tv_sec) * 1'000'000'000 +
                                   static_cast<std::int64_t>(buffer.timestamp.tv_usec) * 1'000;
    frame.camera = index_;
    frame.device_t_ns = device_ns;
    frame.arrival_t_ns = arrival_ns;
    if ((buffer.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
      const bool start_of_exposure =
          (buffer.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
      frame.t_ns = device_ns + (start_of_exposure ? half_exposure_ns_ : -half_exposure_ns_);
    } else {
      frame.t_ns = arrival_ns;
    }
    frame.sequence = sequences_.next(sequence_, frame.t_ns);
    frame.dropped_before = dropped + pending_dropped_;
    pending_dropped_ = 0;
    frames_.fetch_add(1, std::memory_order_relaxed);
    return true;
  }

  // Extends the driver's 32-bit sequence and returns the frames lost before this one; the
  // driver starts counting at 0 on STREAMON.
  std::int64_t countSequence(std::uint32_t sequence) noexcept {
    if (resumed_) {
      // A reopened device counts from 0 again; sequences_ numbers the frames from here on.
      resumed_ = false;
      have_sequence_ = true;
      last_sequence_ = sequence;
      ++sequence_;
      return 0;
    }
    const std::uint32_t gap = have_sequence_ ? sequence - last_sequence_ - 1 : sequence;
    // A sequence going backwards (a driver restarting its count) loses nothing.
    const std::int64_t dropped = gap < 0x80000000u ? gap : 0;
    sequence_ = have_sequence_ ? sequence_ + 1 + dropped : sequence;
    have_sequence_ = true;
    last_sequence_ = sequence;
    dropped_.fetch_add(dropped, std::memory_order_relaxed);
    return dropped;
  }

  void requeue(std::uint32_t index) noexcept {
    v4l2_buffer buffer{};
    buffer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buffer.memory = V4L2_MEMORY_MMAP;
    buffer.index = index;
    // A buffer the driver does not take back is lost to the stream; an unplug shows up at the
    // next poll.
    if (retryIoctl(*io_, fd_, VIDIOC_QBUF, &buffer) == 0) ++buffers_queued_;
  }

  GrabStatus lose() noexcept {
    release();
    return GrabStatus::kDeviceLost;
  }

  // Stops the stream, unmaps and frees the buffers and closes the device; errors are ignored
  // because a device that is gone answers every call with ENODEV.
  void release() noexcept {
    if (fd_ < 0) return;
    if (streaming_) {
      int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      retryIoctl(*io_, fd_, VIDIOC_STREAMOFF, &type);
      streaming_ = false;
    }
    for (const MappedBuffer& buffer : buffers_) io_->munmap(buffer.data, buffer.length);
    buffers_.clear();
    if (buffers_requested_) {
      v4l2_requestbuffers request{};
      request.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      request.memory = V4L2_MEMORY_MMAP;
      retryIoctl(*io_, fd_, VIDIOC_REQBUFS, &request);
      buffers_requested_ = false;
    }
    io_->close(fd_);
    fd_ = -1;
  }

  const CameraIndex index_;
  const std::string path_;
  const std::string spec_;
  const V4l2Options options_;
  const std::shared_ptr<V4l2Io> io_;

  // grab() holds it while it waits (in slices), start() and stop() while they change the device.
  std::mutex mutex_;
  std::atomic<bool> stop_requested_{false};
  int fd_ = -1;
  bool buffers_requested_ = false;
  bool streaming_ = false;
  std::vector<MappedBuffer> buffers_;
  int buffers_queued_ = 0;

  std::uint32_t pixel_format_ = 0;
  int width_px_ = 0;
  int height_px_ = 0;
  std::size_t bytes_per_line_ = 0;
  std::size_t frame_bytes_ = 0;
  TimeNs half_exposure_ns_ = 0;

  bool have_sequence_ = false;
  // Set by reconnect(): the next frame continues sequence_ whatever the driver numbers it.
  bool resumed_ = false;
  SequenceContinuation sequences_;
  std::uint32_t last_sequence_ = 0;
  std::int64_t sequence_ = 0;
  // Drops seen on damaged buffers, reported with the next good frame.
  std::int64_t pending_dropped_ = 0;

  std::atomic<std::int64_t> frames_{0};
  std::atomic<std::int64_t> dropped_{0};
  std::atomic<std::int64_t> incomplete_{0};
};

class V4l2Source final : public FrameSource {
 public:
  V4l2Source(const std::vector<std::string>& device_paths, const std::string& spec,
             const V4l2Options& options, const std::shared_ptr<V4l2Io>& io) {
    for (const std::string& path : device_paths) {
      streams_.push_back(std::make_unique<V4l2Stream>(static_cast<CameraIndex>(streams_.size()),
                                                      path, spec, options, io));
    }
  }
  ~V4l2Source() override { stop(); }

  int cameraCount() const override { return static_cast<int>(streams_.size()); }
  CameraStream& camera(CameraIndex index) override { return *streams_.at(static_cast<std::size_t>(index)); }
  bool live() const override { return true; }
  TimeNs wallOffsetNs() const override { return wall_offset_ns_; }

  void start() override {
    wall_offset_ns_ = wallMinusMonotonicNs();
    try {
      for (auto& stream : streams_) stream->start();
    } catch (...) {
      stop();
      throw;
    }
  }

  void stop() noexcept override {
    for (auto& stream : streams_) stream->stop();
  }

 private:
  std::vector<std::unique_ptr<V4l2Stream>> streams_;
  TimeNs wall_offset_ns_ = 0;
};

}  // namespace

std::optional<std::uint32_t> v4l2PixelFormat(std::string_view name) {
  if (name == "GREY") return V4L2_PIX_FMT_GREY;
  if (name == "Y16" || name == "Y16 ") return V4L2_PIX_FMT_Y16;
  if (name == "YUYV") return V4L2_PIX_FMT_YUYV;
  return std::nullopt;
}

std::string fourccName(std::uint32_t fourcc) {
  std::string name;
  for (int shift = 0; shift < 32; shift += 8) {
    name.push_back(static_cast<char>((fourcc >> shift) & 0xffu));
  }
  while (!name.empty() && (name.back() == ' ' || name.back() == '\0')) name.pop_back();
  return name;
}

Violations V4l2Options::validate() const {
  Checks checks;
  checks.nonNegative("width_px", width_px);
  checks.nonNegative("height_px", height_px);
  checks.require((width_px == 0) == (height_px == 0), "height_px", std::to_string(height_px),
                 "must be set together with width_px (both 0 keep the driver's size)");
  checks.require(pixel_format.empty() || v4l2PixelFormat(pixel_format).has_value(),
                 "pixel_format", pixel_format, "must be GREY, Y16, YUYV or empty");
  checks.inRange("buffer_count", buffer_count, 2, 32);
  checks.nonNegative("exposure_us", exposure_us);
  checks.inRange("frame_rate_hz", frame_rate_hz, 0.0, 10'000.0);
  return checks.take();
}

std::unique_ptr<FrameSource> openV4l2Source(const std::vector<std::string>& device_paths,
                                            const V4l2Options& options,
                                            std::shared_ptr<V4l2Io> io) {
  std::string spec = "v4l2:";
  for (std::size_t i = 0; i < device_paths.size(); ++i) spec += (i ? "," : "") + device_paths[i];
  if (device_paths.empty()) throw InputError(spec, "device", "", "at least one device path is needed");
  throwIfInvalid(spec, options.validate());
  return std::make_unique<V4l2Source>(device_paths, spec, options, io);
}

}  // namespace fingertrack
