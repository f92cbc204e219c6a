#pragma once
// Accuracy of the reconstruction against the simulator's ground truth, per named scenario.
// fingertrack-bench prints and writes these; the tests run short versions and assert the goals.
#include <cstdint>
#include <string>
#include <vector>

#include "fingertrack/pipeline/tracker.hpp"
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
  /// The same for the tracker's own reconstruction of each frame, which the filter's prediction
  /// guided (the prior; the tracker falls back to the chain found without it).
  int prior_full_chain_frames = 0;
  double prior_full_chain_fraction = 0.0;
  int prior_identity_swaps = 0;
  /// Frames with all four markers drawn in both views but not eligible, because at least one
  /// merges with another blob (clutter); the fraction of them with the chain identified, raw and
  /// with the prior.
  int merged_frames = 0;
  double merged_full_chain_fraction = 0.0;
  double prior_merged_full_chain_fraction = 0.0;
  Percentiles segment_us, candidates_us, match_us, reconstruct_us;
  double render_ms_mean = 0.0;

  // Tracking (issue 3): the tracker (prior → reconstruction → filter → gesture) on the same frames.
  /// Fingertip hot spot of every published pose (tracking or predicting) against the truth.
  double tip_rmse_mm = 0.0;
  long tip_samples = 0;
  /// The same hot spot from the raw full chain (no prior, no filter), over frames that have one.
  double raw_tip_rmse_mm = 0.0;
  long raw_tip_samples = 0;
  double alpha_rmse_deg = 0.0;
  double beta_rmse_deg = 0.0;
  /// Frames published as tracking with the tip within 5 mm, over all frames.
  double tracked_fraction = 0.0;
  /// Tip predicted to t + the filter's horizon (and to t + 80 ms) against the truth then.
  double predict_horizon_s = 0.0;
  double predict_rmse_mm = 0.0;
  double predict80_rmse_mm = 0.0;
  /// Angle between estimated and true pointing direction (the distal segment's axis) and, over
  /// frames with α + β ≥ 20° (roll is unobservable with a straight finger), the roll about it.
  double pointing_rmse_deg = 0.0;
  double roll_rmse_deg = 0.0;
  long roll_samples = 0;
  int grab_events = 0;
  int release_events = 0;
  int true_grabs = 0;
  double grab_precision = 0.0;
  double grab_recall = 0.0;
  /// Mean of (GRAB event − scripted grab instant), frames; likewise for RELEASE.
  double grab_latency_frames = 0.0;
  double release_latency_frames = 0.0;
  /// FingerFilter::step() replayed on this run's measurements in a loop of its own, and inside
  /// the pipeline (where rendering and segmentation of 2.6 MB per pair have just evicted the
  /// filter's code and data from the caches).
  Percentiles ekf_step_us;
  Percentiles ekf_step_pipeline_us;
  /// Filled by runNees() only.
  double nees_pos_mean = 0.0;
  double nees_rot_mean = 0.0;
  int nees_runs = 0;
  double nees_band_low = 0.0;
  double nees_band_high = 0.0;
};

/// The scenarios fingertrack-bench runs by default, variants included.
std::vector<AccuracyRun> defaultAccuracyRuns();

AccuracyResult runAccuracy(const AccuracyRun& run, const sim::SimRigOptions& rig_options = {},
                           const TrackerOptions& options = {});

/// NEES of tip position and base orientation over `runs` seeded runs of `scenario` with
/// `frames` frames each, seeds first_seed, first_seed + 1, …; fills the nees_* fields of the
/// returned result (named "<scenario>_nees"). The benchmark's seeds start at 1000; the reported
/// noise of the filter was tuned on seeds from 5000 (docs/filter.md).
AccuracyResult runNees(const std::string& scenario, int runs, int frames,
                       const sim::SimRigOptions& rig_options = {},
                       const TrackerOptions& options = {}, std::uint64_t first_seed = 1000);

Percentiles percentiles(std::vector<double> samples);

/// {"scenarios": {"name": {...}, ...}} with flat keys.
std::string accuracyJson(const std::vector<AccuracyResult>& results, const std::string& machine);
/// Markdown tables for people: raw reconstruction, and tracking (with the NEES line).
std::string accuracyTable(const std::vector<AccuracyResult>& results);
std::string trackingTable(const std::vector<AccuracyResult>& results);

}  // namespace fingertrack::evaluation
