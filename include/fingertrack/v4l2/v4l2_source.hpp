#pragma once
// V4L2 capture backend (docs/v4l2.md): `--source v4l2:/dev/videoA,/dev/videoB`, one CameraStream
// per device, mmap streaming, GREY / Y16 / YUYV converted to 8-bit grey, driver timestamps and
// sequence numbers. All device I/O goes through V4l2Io so tests can run it against a model.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "fingertrack/capture/frame_source.hpp"
#include "fingertrack/core/validation.hpp"
#include "fingertrack/v4l2/v4l2_io.hpp"

namespace fingertrack {

struct V4l2Options {
  /// Frame size to request with VIDIOC_S_FMT; 0 and 0 keep the driver's current size.
  int width_px = 0;
  int height_px = 0;
  /// "GREY", "Y16" or "YUYV" to request; empty keeps the driver's current format when it is
  /// one of them and otherwise picks the first the driver offers in the order GREY, Y16, YUYV.
  std::string pixel_format;
  /// mmap buffers to ask the driver for (it may grant fewer; fewer than 2 is refused).
  int buffer_count = 4;
  /// Exposure to set through V4L2_CID_EXPOSURE_ABSOLUTE (100 µs steps), µs; 0 leaves the
  /// driver's exposure alone. Either way the exposure read back shifts driver timestamps to
  /// mid-exposure.
  int exposure_us = 0;
  /// Frame rate to set with VIDIOC_S_PARM, Hz; 0 leaves the driver's. A driver that cannot set
  /// it, or answers more than 1 % off, is refused.
  double frame_rate_hz = 0.0;

  /// Keys as the fields are named.
  Violations validate() const;
};

/// The V4L2 fourcc of "GREY", "Y16" (or "Y16 ") and "YUYV"; nullopt for anything else.
std::optional<std::uint32_t> v4l2PixelFormat(std::string_view name);
/// A fourcc as its four characters without trailing blanks ("Y16 " → "Y16").
std::string fourccName(std::uint32_t fourcc);

/// One live camera per device path, indexed in the order given. Throws InputError (file
/// "v4l2:<paths joined by ,>") for invalid options; devices are opened only by start().
std::unique_ptr<FrameSource> openV4l2Source(const std::vector<std::string>& device_paths,
                                            const V4l2Options& options,
                                            std::shared_ptr<V4l2Io> io = realV4l2Io());

}  // namespace fingertrack
