#pragma once
// Accuracy of the reconstruction against the simulator's ground truth, per named scenario.
// fingertrack-bench prints and writes these; the tests run short versions and assert the goals.
#include <string>
#include <vector>

#include "fingertrack/pipeline/reconstruction.hpp"
#include "fingertrack/sim/simulator.hpp"

namespace fingertrack::evaluation {

/// Errors deliberately put into what the tracker believes, to show robustness.
struct Perturbation {
  /// Added to the glove's link lengths as the tracker sees them (alternating sign), metres.
  double link_length_error = 0.0;
  /// Relative focal length error of the tracker's calibration (camera 0 +, camera 1 −).
  double focal_error_fraction = 0.0;
  /// Rotation error of camera 1 relative to camera 0 in the tracker's calibration, degrees.
  double rotation_error_deg = 0.0;
};

struct AccuracyRun {
  /// Name in reports; the scenario's name unless a variant is run.
  std::string name;
  sim::ScenarioSpec scenario;
  Perturbation perturbation;
  /// 0: the scenario's own frame count.
  int frames = 0;
};

struct Percentiles {
  double p50 = 0.0;
  double p99 = 0.0;
};

struct AccuracyResult {
  std::string name;
  int frames = 0;
  double fps = 0.0;
  double exposure_s = 0.0;
  double centroid_rmse_px = 0.0;
  long centroid_samples = 0;
  double marker_rmse_mm = 0.0;
  long marker_samples = 0;
  /// Frames with all four markers visible in both views, and those with the chain identified.
  int eligible_frames = 0;
  int full_chain_frames = 0;
  double full_chain_fraction = 0.0;
  int identity_swaps = 0;
  Percentiles segment_us, candidates_us, match_us, reconstruct_us;
  double render_ms_mean = 0.0;
};

/// The scenarios fingertrack-bench runs by default, variants included.
std::vector<AccuracyRun> defaultAccuracyRuns();

AccuracyResult runAccuracy(const AccuracyRun& run, const sim::SimRigOptions& rig_options = {},
                           const ReconstructionOptions& options = {});

Percentiles percentiles(std::vector<double> samples);

/// {"scenarios": {"name": {...}, ...}} with flat keys.
std::string accuracyJson(const std::vector<AccuracyResult>& results, const std::string& machine);
/// A Markdown table for people.
std::string accuracyTable(const std::vector<AccuracyResult>& results);

}  // namespace fingertrack::evaluation
