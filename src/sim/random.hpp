#pragma once
// Counter-based randomness: every random choice of the simulator is derived from a hash of
// (seed, stream, frame, camera), so frames can be rendered in any order with identical bytes.
#include <cmath>
#include <cstdint>

namespace fingertrack::sim::detail {

constexpr std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

constexpr std::uint64_t hashKey(std::uint64_t seed, std::uint64_t stream, std::uint64_t a = 0,
                                std::uint64_t b = 0) {
  return splitmix64(splitmix64(splitmix64(splitmix64(seed) ^ stream) ^ a) ^ b);
}

/// Named streams keep unrelated random choices independent of each other.
enum Stream : std::uint64_t {
  kStreamMotion = 1,
  kStreamTremor,
  kStreamOcclusion,
  kStreamReflections,
  kStreamGlints,
  kStreamNoiseOffset,
  kStreamShotNoise,
  kStreamScene,
  kStreamNoisePool,
};

class Random {
 public:
  explicit Random(std::uint64_t key) : state_(key) {}

  std::uint64_t next() {
    state_ += 0x9e3779b97f4a7c15ULL;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [0, n).
  std::uint64_t below(std::uint64_t n) { return n == 0 ? 0 : next() % n; }
  double normal() {
    // Box–Muller; 1 − u keeps the logarithm finite.
    const double u = 1.0 - uniform();
    const double v = uniform();
    return std::sqrt(-2.0 * std::log(u)) * std::cos(6.283185307179586 * v);
  }

 private:
  std::uint64_t state_;
};

}  // namespace fingertrack::sim::detail
