#pragma once
#include <cstddef>
#include <cstdint>

namespace fingertrack::sim::detail {

/// Fixed-point scale of the noise pool (value = 16 · standard normal) and of the per-pixel
/// noise sigma (value = 16 · sigma in DN): their product is 256 · noise in DN.
inline constexpr double kNoiseFixedPoint = 16.0;

/// out[i] = clamp(scene[i] + black + noise[i] · sigma[i] / 256, 0, 255), rounded. The one
/// per-pixel loop over the whole image, so it lives in its own file compiled for vectorisation.
void composeBackground(const std::uint8_t* scene, const std::uint8_t* sigma,
                       const std::int8_t* noise, int black, std::uint8_t* out,
                       std::size_t pixels);

}  // namespace fingertrack::sim::detail
