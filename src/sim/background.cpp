#include "background.hpp"

namespace fingertrack::sim::detail {

void composeBackground(const std::uint8_t* __restrict scene, const std::uint8_t* __restrict sigma,
                       const std::int8_t* __restrict noise, int black,
                       std::uint8_t* __restrict out, std::size_t pixels) {
  const auto offset = static_cast<std::int16_t>(black);
  for (std::size_t i = 0; i < pixels; ++i) {
    const auto n = static_cast<std::int16_t>((noise[i] * sigma[i] + 128) >> 8);
    const auto v = static_cast<std::int16_t>(scene[i] + offset + n);
    out[i] = static_cast<std::uint8_t>(v < 0 ? 0 : (v > 255 ? 255 : v));
  }
}

}  // namespace fingertrack::sim::detail
