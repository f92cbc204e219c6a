#include "grey_conversion.hpp"

#include <linux/videodev2.h>

#include <cstring>

namespace fingertrack::v4l2 {

int bytesPerPixel(std::uint32_t fourcc) noexcept {
  switch (fourcc) {
    case V4L2_PIX_FMT_GREY: return 1;
    case V4L2_PIX_FMT_Y16: return 2;
    case V4L2_PIX_FMT_YUYV: return 2;
    default: return 0;
  }
}

void convertToGrey(std::uint32_t fourcc, const std::uint8_t* raw, std::size_t bytes_per_line,
                   int width_px, int height_px, Image& out) noexcept {
  const std::size_t pixel_count =
      static_cast<std::size_t>(width_px) * static_cast<std::size_t>(height_px);
  out.width_px = width_px;
  out.height_px = height_px;
  // Same size as last frame: resize() neither allocates nor touches the pixels.
  out.pixels.resize(pixel_count);
  for (int y = 0; y < height_px; ++y) {
    const std::uint8_t* src = raw + static_cast<std::size_t>(y) * bytes_per_line;
    std::uint8_t* dst = out.row(y);
    if (fourcc == V4L2_PIX_FMT_GREY) {
      std::memcpy(dst, src, static_cast<std::size_t>(width_px));
    } else {
      // Y16 is little endian, so its high byte is the odd one; YUYV is Y0 U Y1 V, Y even.
      const int offset = fourcc == V4L2_PIX_FMT_Y16 ? 1 : 0;
      for (int x = 0; x < width_px; ++x) dst[x] = src[2 * x + offset];
    }
  }
}

}  // namespace fingertrack::v4l2
