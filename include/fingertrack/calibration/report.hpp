#pragma once
// The calibration report (docs/calibration.md, "Report"): report.txt with the reprojection RMS
// per camera, samples and outliers, parameters with the solver's uncertainties and advice, and
// PNG plots drawn with OpenCV: the residual histogram, each image's coverage with its residual
// vectors, and an accuracy map of the expected 3-D precision over a slice of the workspace.
#include <array>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "fingertrack/calibration/capture.hpp"
#include "fingertrack/calibration/points_file.hpp"
#include "fingertrack/calibration/self_calibration.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack::calibration {

struct ReportOptions {
  /// Centroid noise assumed for the accuracy map, pixels.
  double pixel_noise_px = 0.1;
  /// Width of every plot; heights follow the image aspect (coverage) or are plot_height_px.
  int plot_width_px = 800;
  int plot_height_px = 500;
  int histogram_bins = 40;
  /// Cells across the accuracy map.
  int map_cells = 100;
  /// With a table frame the accuracy map is the plane z = slice_height_m of the world (the
  /// table top by default); without one, the plane through the samples' centroid facing the
  /// cameras.
  double slice_height_m = 0.0;

  /// Advice is given below these: kept samples, the share of an 8 × 6 grid of each image that
  /// samples reached (converging cameras share only part of each view: a thorough 30 s wave
  /// through the simulated rig's common view reaches 60–80 %)…
  int advise_min_samples = 1000;
  double advise_min_coverage = 0.5;
  /// …and above these: median blob size (a lens out of focus), RMS, outlier share, focal σ.
  double advise_max_blob_px = 20.0;
  double advise_max_rms_px = 0.5;
  double advise_max_outlier_fraction = 0.1;
  double advise_max_focal_sigma_pct = 0.8;

  Violations validate() const;
};

/// What the report knows: the samples, and the capture's counts and blob sizes when it was
/// live (a points file has neither); the solver's result, or its refusal.
struct ReportInput {
  std::span<const PointSample> samples;
  int width_px = 0;
  int height_px = 0;
  const CaptureCounts* counts = nullptr;
  std::span<const SampleBlobs> blobs;
  const SelfCalibrationResult* result = nullptr;
  /// The solver's message when it refused the capture.
  std::string refusal;
};

/// Per sample and camera: observed − reprojected pixel. Inliers reproject their solved point;
/// outliers are triangulated with the solved rig first (nullopt when that fails).
std::vector<std::optional<std::array<Vec2, 2>>> sampleResiduals(const SelfCalibrationResult& result,
                                                                 std::span<const PointSample> samples);

/// The inliers' residual norms binned per camera over [0, range_px); larger ones fall into the
/// last bin. Plot geometry is part of it so that tests can find the bars.
struct ResidualHistogram {
  double range_px = 0.0;
  std::array<std::vector<int>, 2> counts;
  /// Plot area in the PNG, pixels: bins run from x0 to x1, bars grow up from y1 towards y0.
  int x0 = 0, x1 = 0, y0 = 0, y1 = 0;
  double binWidthPx() const { return static_cast<double>(x1 - x0) / static_cast<double>(counts[0].size()); }
  /// Column of the middle of camera c's bar in bin b.
  int barCentreX(int bin, CameraIndex camera) const;
};
ResidualHistogram residualHistogram(const SelfCalibrationResult& result, std::span<const PointSample> samples,
                                    const ReportOptions& options);

/// Expected 3-D precision (RMS of the triangulation error for pixel_noise_px per coordinate)
/// over the slice, and where it is.
struct AccuracyMap {
  int cols = 0, rows = 0;
  /// Per cell, row-major; NaN where a camera does not see the point.
  std::vector<double> sigma;
  /// Cell (i, j) lies at origin + (i + ½) · step · u + (j + ½) · step · v, world frame.
  Vec3 origin{0, 0, 0}, u{1, 0, 0}, v{0, 1, 0};
  double step = 0.0;
  bool table_frame = false;
};
AccuracyMap accuracyMap(const SelfCalibrationResult& result, std::span<const PointSample> samples,
                        const ReportOptions& options);

/// One sentence per problem, each telling what to do; empty for a good capture.
std::vector<std::string> calibrationAdvice(const ReportInput& input, const ReportOptions& options);

/// The report as text (parameters, counts, coverage, advice).
std::string reportText(const ReportInput& input, const ReportOptions& options);

/// Writes DIR/report.txt, DIR/coverage_cam0.png, DIR/coverage_cam1.png and, with a result,
/// DIR/residual_histogram.png and DIR/accuracy_map.png. Creates DIR. Throws InputError when
/// something cannot be written.
void writeReport(const std::string& directory, const ReportInput& input, const ReportOptions& options);

}  // namespace fingertrack::calibration
