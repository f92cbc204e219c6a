#pragma once
// Measures the look of IR frames (background histogram, noise, blob profile, saturation, halo)
// on real frames and on simulated frames at a matched blob size, and prints both side by side.
#include <ostream>
#include <string>

namespace fingertrack::sim {

struct RealismOptions {
  std::string real_dir;
  int sim_frames = 20;
};

/// Writes the Markdown report of docs/realism.md to `out`. Throws InputError for a bad dir.
void writeRealismReport(const RealismOptions& options, std::ostream& out);

}  // namespace fingertrack::sim
