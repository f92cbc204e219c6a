#pragma once
// `fingertrack-bench perf` (issue 7): the project's segmentation against OpenCV's usual answers
// and against a plain memory-read pass over the same frames, and the full processing of a
// stereo pair (segmentation, candidates, matching, filter, pose message encoded) against the
// memory-read time of the pair. Frames are "cold": taken round-robin from a ring at least 4× the
// last-level cache, so every frame comes from DRAM as a camera's frame does. Ratios are computed
// per repeat within one run, so the machine's load affects both sides of each ratio alike.
#include <cstdint>
#include <string>
#include <vector>

#include "latency.hpp"

namespace fingertrack::bench {

struct PerfOptions {
  /// Size of the frame ring, MiB; 0: 4 × the last-level cache (sysfs).
  double ring_mib = 0.0;
  /// Passes over the ring per segmentation method (the ratios' spread is over these).
  int repeats = 3;
  /// Consecutive simulated pairs rendered per configuration; the ring plays them forwards and
  /// backwards so that the motion the filter sees stays continuous.
  int distinct_pairs = 120;
  /// The OpenCV baselines take milliseconds per frame: they visit every n-th ring frame.
  int opencv_stride = 8;
  /// Also the tables against resolution and clutter.
  bool tables = true;
};

/// Cold single-frame segmentation at 1280 × 1024, 4 markers + 4 glints.
struct SegmentComparison {
  int width_px = 0, height_px = 0;
  double blobs_per_frame = 0.0;
  std::int64_t ring_frames = 0;
  /// Per frame, over all repeats.
  Spread floor, segment, segment_scalar, segment_avx2, segment_avx512, ccws, contours;
  /// One frame in cache, segmented (and read) again and again: the computation without DRAM.
  Spread floor_hot, segment_hot;
  bool has_avx2 = false, has_avx512 = false;
  /// The kernel segment() settled on after timing the candidates on the first cold frames, and
  /// each candidate's median there (SegmentKernelTrials).
  std::string chosen_kernel;
  std::vector<std::pair<std::string, double>> trial_median_us;
  /// Per repeat: p50 ratios.
  std::vector<double> vs_floor, speedup_vs_ccws, speedup_vs_contours;
};

/// The full step on cold stereo pairs.
struct PairRun {
  int width_px = 0, height_px = 0;
  int spurious_per_image = 0;
  std::int64_t ring_pairs = 0;
  double blobs_per_image = 0.0;
  /// Pairs with the whole chain identified (a sanity check that the work is the real one).
  double full_chain_fraction = 0.0;
  /// Both images on the calling thread, and image 1 on PairSegmenter's worker.
  Spread one_core, two_cores;
  /// The one-core pairs in the thread's CPU time: the wall times above include preemption by
  /// other jobs, this does not.
  Spread one_core_cpu;
  /// The memory-read pass over both images of the pair.
  Spread floor_pair;
  /// One-core run, per stage: p50 / p99 (µs).
  Spread segment, candidates, match, filter, encode;
  /// Matching alone on the one-core pairs' undistorted points, thread CPU time (µs): epipolar
  /// candidates + chain matcher without a prior, and with the filter's predicted markers gating
  /// the blobs by their reprojections before triangulation (findStereoCandidatesNearPrior).
  /// The prior figures cover the pairs with a prediction.
  Spread matching, matching_prior;
  /// The host's tail at the same point: a register-only loop calibrated to the matching's
  /// median, timed right after it on each pair (from the 64th measured pair on), same clock;
  /// one for each of the two matchings.
  Spread matching_reference, matching_prior_reference;
  /// Of those pairs: the prior-gated chain is the same full chain as the pipeline's.
  double prior_same_chain_fraction = 0.0;
  /// One core: pairs per second of the tracking thread's CPU time.
  double pairs_per_s = 0.0;
  std::int64_t worker_pairs = 0, taken_back_pairs = 0;
};

struct PerfResult {
  PerfOptions options;
  std::int64_t llc_bytes = 0;
  std::int64_t ring_bytes = 0;
  std::string kernel;
  double load_average_1min = 0.0;
  SegmentComparison segmentation;
  /// 1280 × 1024 with 20 spurious blobs per image: the headline pair.
  PairRun pair;
  PairRun pair_640;
  /// Only when options.tables: 640 × 480, 1280 × 1024, 2048 × 2048 at 20 spurious blobs, and
  /// 0, 20, 50, 200 spurious blobs at 1280 × 1024.
  std::vector<PairRun> by_resolution, by_clutter;
};

struct PerfGoals {
  double segment_vs_floor = 1.5;
  double speedup_vs_ccws = 20.0;
  double speedup_vs_contours = 2.5;
  double pair_vs_floor_p50 = 2.0;
  double pair_vs_floor_p99 = 5.0;
  double pairs_per_s_1280 = 3000.0;
  double pairs_per_s_640 = 9000.0;
  double match50_p99_us = 20.0;
  double match50_prior_p99_us = 5.0;
  double match200_p99_us = 100.0;
};

/// Throws InputError for bad options.
PerfResult runPerf(const PerfOptions& options);

std::string perfTable(const PerfResult& result);
/// One JSON object with flat headline keys (segment_vs_floor, pair_p50_us, …) and the tables.
std::string perfJson(const PerfResult& result, const std::string& machine);
/// The "Performance (issue 7)" section's body for docs/benchmarks.md (without its heading).
std::string perfMarkdown(const PerfResult& result);

}  // namespace fingertrack::bench
