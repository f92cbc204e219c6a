#pragma once
// Raw V4L2 frame → 8-bit grey, the only place that knows the byte layouts.
#include <cstddef>
#include <cstdint>

#include "fingertrack/core/image.hpp"

namespace fingertrack::v4l2 {

/// Bytes per pixel of the formats the backend reads (GREY 1, Y16 2, YUYV 2), 0 for others.
int bytesPerPixel(std::uint32_t fourcc) noexcept;

/// Writes the grey image of a raw frame into `out` (width × height, reusing its memory). GREY is
/// copied; Y16 (little endian) keeps its high byte, i.e. the value / 256; YUYV keeps Y.
void convertToGrey(std::uint32_t fourcc, const std::uint8_t* raw, std::size_t bytes_per_line,
                   int width_px, int height_px, Image& out) noexcept;

}  // namespace fingertrack::v4l2
