#pragma once
// Threshold segmentation of 8-bit IR images into bright blobs with (I − threshold)-weighted
// centroids. Runs on the tracking path: no allocation once the output vectors have grown to the
// scene's blob count, and no exceptions. docs/segmentation.md describes the algorithm.
#include <vector>

#include "fingertrack/core/image.hpp"
#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"
#include "fingertrack/vision/segment_kernel.hpp"

namespace fingertrack {

struct Blob {
  /// Intensity-weighted centroid, weights (I − threshold), pixel-centre origin, distorted pixels.
  Vec2 centroid_px{0, 0};
  /// Σ (I − threshold) over the blob.
  double weight = 0.0;
  int area_px = 0;
  int peak = 0;
  /// Pixels at 255.
  int saturated_px = 0;
  /// Bounding box, inclusive.
  int min_x = 0, min_y = 0, max_x = 0, max_y = 0;
  /// Full axis lengths of the uniform ellipse with the blob's weighted second moments, each
  /// pixel counted as a unit square (so a uniform disc of diameter d gives d, d, and a single
  /// pixel gives 2/√3 ≈ 1.15 on both axes instead of zero).
  double major_axis_px = 0.0;
  double minor_axis_px = 0.0;

  double elongation() const { return major_axis_px / minor_axis_px; }
  /// area / bounding-box area.
  double fill() const {
    return static_cast<double>(area_px) /
           (static_cast<double>(max_x - min_x + 1) * static_cast<double>(max_y - min_y + 1));
  }
};

struct SegmentOptions {
  /// Pixels strictly brighter than this belong to blobs. 0..254. Retroreflective balls
  /// saturate, but their halo reaches ~18 % of the peak (docs/realism.md), and at low thresholds
  /// the halos and blurred edges of two neighbouring blobs bridge them into one. 190 keeps a ball
  /// apart from a neighbouring ball or glint down to about the 1 px gap that counts as merged
  /// (at 140, 0.2 % of cluttered frames still merged; at 180, 0.1 % of bent-finger frames) and
  /// stays above a lit room's background; higher thresholds cost centroid accuracy (at 200 the
  /// chess scenario's centroids pass 0.1 px RMS). fingertrack-bench measures all of it.
  int threshold = 190;
  int min_area_px = 3;
  int max_area_px = 4000;
  /// major_axis / minor_axis above this is not a ball (streaks, text strokes, cable glints).
  double max_elongation = 4.0;
  /// area / bounding-box area below this is not a ball (rings, hollow glints, diagonal strokes).
  double min_fill = 0.25;

  Violations validate() const;
};

/// Reusable working memory of segment(); one per camera thread.
struct SegmentScratch {
  /// Runs of bright pixels, [run_start, run_end] inclusive, in raster order.
  std::vector<int> run_start, run_end, run_row, run_label;
  /// Union-find forest over runs; a root is always the earliest run of its component.
  std::vector<int> parent;
  /// Per component: its root run, whose first pixel is the origin of the moment sums.
  std::vector<int> first_run;
  /// Per component; coordinates relative to the component's first pixel.
  std::vector<double> sum_w, sum_wx, sum_wy, sum_wxx, sum_wxy, sum_wyy;
  std::vector<int> area, peak, saturated, min_x, min_y, max_x, max_y;
  /// Which row-scan kernel this scratch's frames are fastest with, found on its first frames.
  SegmentKernelTrials kernel_trials;
};

/// Segments `image` into `out` (cleared first), blobs in raster order of their first pixel.
/// Blobs failing the area or shape limits are left out. Expects valid options (validate());
/// a threshold outside 0..254 is clamped into that range.
void segment(const ImageView& image, const SegmentOptions& options, SegmentScratch& scratch,
             std::vector<Blob>& out);

}  // namespace fingertrack
