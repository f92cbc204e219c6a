#pragma once
// Writes simulated frames as a replay directory (docs/simulator.md, "Replay directory"):
// left/NNNNNN.png (camera 0), right/NNNNNN.png (camera 1), frames.csv, truth.csv,
// calibration.yaml and glove.yaml.
#include <string>

#include "fingertrack/sim/simulator.hpp"

namespace fingertrack::sim {

/// Renders frames [first, first + count) of `simulator` into `dir` (created if missing).
/// Throws InputError when the range is outside the scenario or a file cannot be written.
void writeReplay(const std::string& dir, Simulator& simulator, int first, int count);

/// Sub-directory of a camera's PNGs: left (0), right (1), cameraK beyond.
std::string cameraDirectoryName(CameraIndex camera);

/// Header line of truth.csv (without newline).
std::string truthCsvHeader(int camera_count);
/// One truth.csv line (without newline).
std::string truthCsvLine(const FrameTruth& truth);

}  // namespace fingertrack::sim
