#pragma once
// Offline stereo self-calibration from one waved marker (docs/calibration.md): an essential
// matrix from nominal intrinsics, then a robust Ceres bundle adjustment over both cameras'
// focal lengths, principal points (regularised towards the image centre), radial distortion,
// the rotation and unit translation from camera 0 to camera 1 and every sample's 3-D point.
// A capture whose focal lengths stay undetermined is refused, never written.
#include <array>
#include <span>
#include <string>
#include <vector>

#include "fingertrack/calibration/points_file.hpp"
#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack::calibration {

struct SelfCalibrationOptions {
  int width_px = 1280;
  int height_px = 1024;
  /// Rough focal length for the initial estimate; 0 uses the image width (about 53° field of view).
  double focal_guess_px = 0.0;
  /// Measured distance between the camera centres; 0 leaves the baseline at 1 (unknown scale).
  double baseline_m = 0.0;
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

  Violations validate() const;
};

struct CameraReport {
  double focal_px = 0.0;
  double focal_sigma_px = 0.0;
  double focal_sigma_pct = 0.0;
  Vec2 principal_px{0, 0};
  Vec2 principal_sigma_px{0, 0};
  double k1 = 0.0, k2 = 0.0;
  /// RMS of the 2-D residual norm over the inliers.
  double rms_px = 0.0;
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
  /// Solver iterations over all bundle adjustments.
  int bundle_iterations = 0;
};

/// Throws InputError(source, key, value, rule) for invalid options or samples and for a capture
/// that does not determine the calibration (too few samples, too many outliers, focal lengths
/// undetermined, poor fit). `source` names the points file in messages.
SelfCalibrationResult selfCalibrate(std::span<const PointSample> samples,
                                    const SelfCalibrationOptions& options,
                                    const std::string& source = "points");

/// The report as text for people: parameters with uncertainties, RMS, inliers and outliers.
std::string formatReport(const SelfCalibrationResult& result);

}  // namespace fingertrack::calibration
