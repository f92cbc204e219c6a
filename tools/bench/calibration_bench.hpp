#pragma once
// `fingertrack-bench calibration` (issue 5): simulated 30 s waves with glove and wand captures on
// the default converging rig and on a near-parallel rig, solved by the self-calibration and
// measured against the truth (calibration/calibration_scenario.hpp defines every figure).
#include <cstdint>
#include <string>
#include <vector>

#include "fingertrack/calibration/calibration_scenario.hpp"

namespace fingertrack::bench {

struct CalibrationBenchOptions {
  int samples = 3000;
  int glove_frames = 1000;
  int wand_frames = 300;
  double noise_px = 0.1;
  double outlier_fraction = 0.1;
  std::uint64_t seed = 1;
  /// Scenario names to run (empty: all).
  std::vector<std::string> scenarios;
};

struct CalibrationBenchRun {
  calibration::CalibrationScenario scenario;
  std::string description;
  calibration::CalibrationMetrics metrics;
};

/// The goals, checked by calibrationGoalsMet and asserted by tests/calibration.
struct CalibrationGoals {
  double reprojection_ratio = 1.05;
  double focal_error_pct = 0.5;
  double rotation_error_deg = 0.05;
  double translation_direction_error_deg = 0.1;
  double baseline_error_pct = 0.2;
  double triangulation_ratio = 1.2;
  /// CPU seconds of the solve (one thread).
  double seconds = 5.0;
};

/// Throws InputError for an unknown scenario name or bad options.
std::vector<CalibrationBenchRun> runCalibrationBench(const CalibrationBenchOptions& options);

bool calibrationGoalsMet(const calibration::CalibrationMetrics& m, const CalibrationGoals& goals = {});
std::string calibrationTable(const std::vector<CalibrationBenchRun>& runs);
/// One JSON object with `scenarios` holding one object per rig.
std::string calibrationJson(const std::vector<CalibrationBenchRun>& runs, const std::string& machine);
/// The "Calibration" section's body for docs/benchmarks.md (without its heading).
std::string calibrationMarkdown(const std::vector<CalibrationBenchRun>& runs);

}  // namespace fingertrack::bench
