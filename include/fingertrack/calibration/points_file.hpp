#pragma once
// Points file of a wand capture: one waved marker seen by cameras 0 and 1, as CSV with the header
// `t_ns,u0,v0,u1,v1` and raw (distorted) pixel centroids, so a capture can be calibrated again
// offline and sent with a bug report.
#include <array>
#include <span>
#include <string>
#include <vector>

#include "fingertrack/core/types.hpp"

namespace fingertrack::calibration {

struct PointSample {
  TimeNs t_ns = 0;
  /// Distorted pixel of the marker in camera 0 and camera 1.
  std::array<Vec2, 2> pixel{Vec2(0, 0), Vec2(0, 0)};
};

inline constexpr const char* kPointsHeader = "t_ns,u0,v0,u1,v1";

/// Throws InputError(path, "line N", text, rule) for the first bad line.
std::vector<PointSample> readPointsFile(const std::string& path);
/// Throws InputError when the file cannot be written.
void writePointsFile(const std::string& path, std::span<const PointSample> samples);

}  // namespace fingertrack::calibration
