#pragma once
// A simulated calibration measured against its ground truth: a wave, optionally a glove and a
// wand capture on a simulated rig, solved by selfCalibrate, and the figures of issue 5 (the
// benchmark `fingertrack-bench calibration` and tests/calibration share this one definition).
#include <cstdint>
#include <string>

#include "fingertrack/calibration/ball_simulation.hpp"
#include "fingertrack/calibration/self_calibration.hpp"
#include "fingertrack/calibration/wave_simulation.hpp"
#include "fingertrack/sim/sim_rig.hpp"

namespace fingertrack::calibration {

struct CalibrationScenario {
  std::string name = "converging";
  sim::SimRigOptions rig;
  /// A 30 s wave at 100 Hz.
  WaveOptions wave{3000, 0.1, 1, 0.1};
  bool glove = true;
  GloveModel glove_model;
  BallCaptureOptions glove_capture{300, 0.1, 2, 0.1};
  bool wand = false;
  double wand_length_m = 0.3;
  BallCaptureOptions wand_capture{300, 0.1, 3, 0.1};
  /// The solver's focal guess as a multiple of the true focal length; 0 uses its default.
  double focal_guess_factor = 0.0;
  /// Error of the taped baseline (--baseline-m) the solver is given: half a millimetre.
  double tape_error_m = 0.0005;
  /// The held-out trajectory the triangulation ratio is measured on (no outliers).
  WaveOptions held_out{1000, 0.1, 1000, 0.0};
};

struct CalibrationMetrics {
  int samples = 0;
  int outliers = 0;
  int true_outliers = 0;
  int ball_frames_used = 0;
  /// RMS of the 2-D residual norm over the inlier observations, and the same for the true
  /// calibration with only the sample points refined (triangulated).
  double reprojection_rmse_px = 0.0;
  double true_reprojection_rmse_px = 0.0;
  double reprojection_ratio = 0.0;
  /// Worst camera.
  double focal_sigma_pct = 0.0;
  double focal_error_pct = 0.0;
  double principal_error_px = 0.0;
  double rotation_error_deg = 0.0;
  double translation_direction_error_deg = 0.0;
  /// |baseline − true| / true after the tape's scale and, separately, the known distances' scale.
  double baseline_error_pct_tape = 0.0;
  double baseline_error_pct_distances = 0.0;
  /// Held-out 3-D RMS error with the estimated calibration over the same with the true one,
  /// both after the best rigid alignment onto the truth (the table frame fixes the frame in use;
  /// shape and scale remain): with the known distances' scale (the tape's when there are none),
  /// with the tape's, and unaligned in camera 0's frame.
  double triangulation_rmse_m = 0.0;
  double true_triangulation_rmse_m = 0.0;
  double triangulation_ratio = 0.0;
  double triangulation_ratio_tape = 0.0;
  double triangulation_ratio_unaligned = 0.0;
  /// Wall time of selfCalibrate (identification included), and the CPU time of its thread, which
  /// a machine shared with other jobs does not inflate (the solver runs on one thread).
  double seconds = 0.0;
  double cpu_seconds = 0.0;
  SelfCalibrationResult result;
};

/// Throws InputError when the scenario is invalid or the solver refuses the capture.
CalibrationMetrics runCalibrationScenario(const CalibrationScenario& scenario);

}  // namespace fingertrack::calibration
