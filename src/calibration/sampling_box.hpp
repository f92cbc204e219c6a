#pragma once
// The box of positions the simulated captures draw from (wave_simulation, ball_simulation).
#include <random>
#include <string>

#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack::calibration {

inline void checkBox(Checks& c, const Vec3& box_min, const Vec3& box_max) {
  for (int i = 0; i < 3; ++i)
    c.require(std::isfinite(box_min[i]) && std::isfinite(box_max[i]) && box_min[i] < box_max[i],
              "box_min[" + std::to_string(i) + "]", formatValue(box_min[i]), "must be finite and below box_max");
}

inline Vec3 uniformInBox(const Vec3& box_min, const Vec3& box_max, std::mt19937_64& random) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Vec3 p;
  for (int i = 0; i < 3; ++i) p[i] = box_min[i] + unit(random) * (box_max[i] - box_min[i]);
  return p;
}

}  // namespace fingertrack::calibration
