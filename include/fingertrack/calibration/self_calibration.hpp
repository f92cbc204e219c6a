#pragma once
// Offline stereo self-calibration from one waved marker (docs/calibration.md): an essential
// matrix from nominal intrinsics, then a robust Ceres bundle adjustment over both cameras'
// focal lengths, principal points (regularised towards the image centre), radial distortion,
// the rotation and unit translation from camera 0 to camera 1 and every sample's 3-D point.
// Captures of balls at known distances (the glove, a wand: ball_capture.hpp) add distance
// residuals, which determine the focal lengths on converging rigs and give the metric scale.
// A capture whose focal lengths stay undetermined is refused, never written.
#include <array>
#include <span>
#include <string>
#include <vector>

#include "fingertrack/calibration/ball_capture.hpp"
#include "fingertrack/calibration/points_file.hpp"
#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack::calibration {

struct SelfCalibrationOptions {
  int width_px = 1280;
  int height_px = 1024;
  /// Rough focal length for the initial estimate; 0 uses the image width (about 53° field of view).
  double focal_guess_px = 0.0;
  /// Measured distance between the camera centres (tape). 0: the scale comes from the known
  /// distances of ball captures if there are any, else the baseline stays 1 (unknown scale).
  double baseline_m = 0.0;
  /// Accuracy of the known distances (the glove's link lengths, the wand's length), one sigma.
  double known_distance_sigma_m = 0.0002;
  bool solve_k2 = true;
  /// Prior on the principal point: image centre ± this (one sigma). Two views do not determine
  /// principal points and focal lengths together (7 constraints of the fundamental matrix), so
  /// the focal lengths' precision hangs on this prior (docs/calibration.md).
  double principal_point_sigma_px = 5.0;
  /// Scale of the robust (Huber) loss on pixel residuals.
  double robust_loss_px = 1.0;
  /// A sample is an outlier when its larger residual exceeds max(this, 5 robust sigmas).
  double outlier_threshold_px = 1.0;
  /// RANSAC threshold of the initial essential matrix, pixels at the nominal focal length; loose
  /// because distortion and the focal length are still unknown.
  double ransac_threshold_px = 8.0;
  int min_samples = 100;
  /// Refusal rules: focal-length standard deviation, reprojection RMS, outlier share.
  double max_focal_sigma_pct = 1.0;
  double max_rms_px = 1.0;
  double max_outlier_fraction = 0.3;
  /// A ball capture needs at least this many identified frames to count.
  int min_ball_frames = 20;

  Violations validate() const;
};

struct CameraReport {
  double focal_px = 0.0;
  double focal_sigma_px = 0.0;
  double focal_sigma_pct = 0.0;
  Vec2 principal_px{0, 0};
  Vec2 principal_sigma_px{0, 0};
  double k1 = 0.0, k2 = 0.0;
  double k1_sigma = 0.0, k2_sigma = 0.0;
  /// RMS of the 2-D residual norm over the inliers.
  double rms_px = 0.0;
};

struct BallCaptureReport {
  std::string name;
  IdentificationCounts identification;
  /// Identified frames that also fit the final calibration.
  int frames_used = 0;
  /// RMS of (measured − known) distance over the used frames, metres (after scale).
  double distance_rms_m = 0.0;
};

struct SelfCalibrationResult {
  /// Camera 0 at the origin of the world frame; T_cam1_cam0 holds the solved R and T.
  Rig rig;
  std::array<CameraReport, 2> cameras;
  int samples = 0;
  int inliers = 0;
  int outliers = 0;
  /// Per input sample.
  std::vector<bool> inlier;
  /// Per input sample: its solved point in camera 0 (zero for outliers), metres when scaled.
  std::vector<Vec3> points_cam0;
  bool metric = false;
  /// The scale written: "tape" (baseline_m), "glove"/"wand" (known distances) or "none".
  std::string scale_source = "none";
  /// Baseline fixed by the known distances of the ball captures, with its sigma (0 without).
  double distance_baseline_m = 0.0;
  double distance_baseline_sigma_m = 0.0;
  /// Uncertainty of the relative pose: the rotation (RMS angle over the three axes) and the
  /// translation direction, from the covariance.
  double rotation_sigma_deg = 0.0;
  double translation_direction_sigma_deg = 0.0;
  std::vector<BallCaptureReport> ball_captures;
  /// Solver iterations over all bundle adjustments.
  int bundle_iterations = 0;
};

/// Throws InputError(source, key, value, rule) for invalid options or samples and for a capture
/// that does not determine the calibration (too few samples, samples on a line, too many
/// outliers, a ball capture that is unusable or mostly unidentified, focal lengths undetermined,
/// poor fit). `source` names the points file in messages. `ball_captures` (glove, wand) are
/// identified with the wave's epipolar geometry and add their known distances.
SelfCalibrationResult selfCalibrate(std::span<const PointSample> samples,
                                    const SelfCalibrationOptions& options,
                                    const std::string& source = "points",
                                    std::span<const BallCapture> ball_captures = {});

/// The report as text for people: parameters with uncertainties, RMS, inliers and outliers.
std::string formatReport(const SelfCalibrationResult& result);

}  // namespace fingertrack::calibration
