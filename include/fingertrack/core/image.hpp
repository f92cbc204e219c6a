#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace fingertrack {

/// Non-owning view of an 8-bit grey image. Row r starts at data + r * stride_bytes.
struct ImageView {
  const std::uint8_t* data = nullptr;
  int width_px = 0;
  int height_px = 0;
  std::ptrdiff_t stride_bytes = 0;

  const std::uint8_t* row(int r) const { return data + r * stride_bytes; }
  std::uint8_t at(int x, int y) const { return row(y)[x]; }
  bool empty() const { return data == nullptr || width_px <= 0 || height_px <= 0; }
};

/// Owning 8-bit grey image with tightly packed rows.
struct Image {
  int width_px = 0;
  int height_px = 0;
  std::vector<std::uint8_t> pixels;

  Image() = default;
  Image(int width, int height, std::uint8_t fill = 0)
      : width_px(width), height_px(height),
        pixels(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), fill) {}

  std::uint8_t* row(int r) { return pixels.data() + static_cast<std::ptrdiff_t>(r) * width_px; }
  const std::uint8_t* row(int r) const {
    return pixels.data() + static_cast<std::ptrdiff_t>(r) * width_px;
  }
  ImageView view() const { return {pixels.data(), width_px, height_px, width_px}; }
};

}  // namespace fingertrack
