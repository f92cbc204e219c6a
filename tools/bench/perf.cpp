#include "perf.hpp"

#include <stdlib.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iostream>
#include <limits>
#include <numeric>
#include <optional>
#include <sstream>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/evaluation/accuracy.hpp"
#include "fingertrack/matching/chain_matcher.hpp"
#include "fingertrack/pipeline/tracker.hpp"
#include "fingertrack/publish/messages.hpp"
#include "fingertrack/sim/sim_rig.hpp"
#include "fingertrack/sim/simulator.hpp"
#include "fingertrack/stereo/epipolar.hpp"
#include "fingertrack/vision/pair_segmenter.hpp"
#include "fingertrack/vision/segmentation_kernels.hpp"

namespace fingertrack::bench {
namespace {

using Clock = std::chrono::steady_clock;

double microsecondsBetween(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::micro>(b - a).count();
}

/// Results go here so that no measured computation can be optimised away.
volatile std::uint64_t g_sink = 0;

Spread spreadOf(const std::vector<double>& samples) {
  Spread s;
  s.samples = static_cast<std::int64_t>(samples.size());
  if (samples.empty()) return s;
  s.max_us = *std::max_element(samples.begin(), samples.end());
  const evaluation::Percentiles p = evaluation::percentiles(samples);
  s.p50_us = p.p50;
  s.p99_us = p.p99;
  return s;
}

double median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  return values[values.size() / 2];
}

double ratio(double a, double b) { return b > 0.0 ? a / b : 0.0; }

// ---------------------------------------------------------------------------------------------
// The machine.

/// Size of the highest-level data or unified cache of CPU 0, bytes; 0 when sysfs does not say.
std::int64_t lastLevelCacheBytes() {
  int best_level = -1;
  std::int64_t best_size = 0;
  for (int index = 0; index < 16; ++index) {
    const std::string dir = "/sys/devices/system/cpu/cpu0/cache/index" + std::to_string(index) + "/";
    std::ifstream level_file(dir + "level"), size_file(dir + "size"), type_file(dir + "type");
    int level = 0;
    std::string size, type;
    if (!(level_file >> level) || !(size_file >> size) || !(type_file >> type)) continue;
    if (type == "Instruction" || size.empty()) continue;
    std::int64_t bytes = std::atoll(size.c_str());
    switch (size.back()) {
      case 'K': bytes <<= 10; break;
      case 'M': bytes <<= 20; break;
      case 'G': bytes <<= 30; break;
      default: break;
    }
    if (level > best_level) {
      best_level = level;
      best_size = bytes;
    }
  }
  return best_size;
}

// ---------------------------------------------------------------------------------------------
// The floor: read every pixel once, as fast as the core can.

std::uint64_t sumScalar(const ImageView& image) {
  std::uint64_t sum = 0;
  for (int y = 0; y < image.height_px; ++y) {
    const std::uint8_t* row = image.row(y);
    for (int x = 0; x < image.width_px; ++x) sum += row[x];
  }
  return sum;
}

#if defined(__x86_64__) || defined(__i386__)
/// Four independent accumulators of _mm256_sad_epu8 (byte sums into 64-bit lanes), 128 bytes
/// per step: the loads are all the work.
__attribute__((target("avx2"))) std::uint64_t sumAvx2(const ImageView& image) {
  const __m256i zero = _mm256_setzero_si256();
  __m256i a0 = zero, a1 = zero, a2 = zero, a3 = zero;
  std::uint64_t tail = 0;
  for (int y = 0; y < image.height_px; ++y) {
    const std::uint8_t* row = image.row(y);
    int x = 0;
    for (; x + 128 <= image.width_px; x += 128) {
      const auto* p = reinterpret_cast<const __m256i*>(row + x);
      a0 = _mm256_add_epi64(a0, _mm256_sad_epu8(_mm256_loadu_si256(p), zero));
      a1 = _mm256_add_epi64(a1, _mm256_sad_epu8(_mm256_loadu_si256(p + 1), zero));
      a2 = _mm256_add_epi64(a2, _mm256_sad_epu8(_mm256_loadu_si256(p + 2), zero));
      a3 = _mm256_add_epi64(a3, _mm256_sad_epu8(_mm256_loadu_si256(p + 3), zero));
    }
    for (; x < image.width_px; ++x) tail += row[x];
  }
  const __m256i sum = _mm256_add_epi64(_mm256_add_epi64(a0, a1), _mm256_add_epi64(a2, a3));
  alignas(32) std::uint64_t lanes[4];
  _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), sum);
  return lanes[0] + lanes[1] + lanes[2] + lanes[3] + tail;
}
#endif

std::uint64_t memoryRead(const ImageView& image) {
#if defined(__x86_64__) || defined(__i386__)
  static const bool avx2 = __builtin_cpu_supports("avx2");
  if (avx2) return sumAvx2(image);
#endif
  return sumScalar(image);
}

// ---------------------------------------------------------------------------------------------
// The ring of cold frames.

class FrameRing {
 public:
  explicit FrameRing(std::int64_t bytes)
      : storage_(static_cast<std::size_t>(bytes) + kAlign), bytes_(bytes) {
    const auto address = reinterpret_cast<std::uintptr_t>(storage_.data());
    base_ = storage_.data() + (kAlign - address % kAlign) % kAlign;
  }

  /// Lays the ring out for images of this size; returns the number of slots.
  std::int64_t layout(int width, int height) {
    width_ = width;
    height_ = height;
    const auto image_bytes = static_cast<std::int64_t>(width) * height;
    slot_bytes_ = (image_bytes + kAlign - 1) / kAlign * kAlign;
    slots_ = bytes_ / slot_bytes_;
    return slots_;
  }
  std::int64_t slots() const { return slots_; }
  ImageView view(std::int64_t slot) const {
    return {base_ + slot * slot_bytes_, width_, height_, width_};
  }
  void store(std::int64_t slot, const Image& image) {
    std::memcpy(base_ + slot * slot_bytes_, image.pixels.data(), image.pixels.size());
  }
  std::int64_t bytes() const { return bytes_; }

 private:
  static constexpr std::int64_t kAlign = 64;
  std::vector<std::uint8_t> storage_;
  std::uint8_t* base_ = nullptr;
  std::int64_t bytes_ = 0;
  int width_ = 0, height_ = 0;
  std::int64_t slot_bytes_ = 0, slots_ = 0;
};

sim::ScenarioSpec sceneWith(int spurious_per_image, int frames) {
  sim::ScenarioSpec spec = sim::scenarioByName("slow");
  spec.glints_per_image = spurious_per_image;
  spec.static_reflections = 0;
  spec.frames = frames;
  return spec;
}

/// Glints bright and large enough that segmentation keeps every one (unless it merges with
/// another blob): "spurious blobs" are blobs the matcher has to consider.
sim::RenderOptions brightGlints() {
  sim::RenderOptions options;
  options.glint_min_peak_dn = 230.0;
  options.glint_min_radius_px = 1.5;
  return options;
}

/// CPU time of the calling thread: what "on one core" costs, whatever else the machine runs.
double threadCpuMicroseconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e6 * static_cast<double>(t.tv_sec) + 1e-3 * static_cast<double>(t.tv_nsec);
}

Rig rigOfSize(int width, int height) {
  sim::SimRigOptions options;
  options.width_px = width;
  options.height_px = height;
  return sim::makeRig(options);
}

// ---------------------------------------------------------------------------------------------
// Single-frame segmentation against OpenCV and the floor.

/// The OpenCV baselines, their buffers reused between frames; single-threaded (cv::setNumThreads).
class OpenCvBaselines {
 public:
  explicit OpenCvBaselines(int threshold) : threshold_(threshold) {}

  void connectedComponents(const ImageView& image) {
    cv::threshold(wrap(image), binary_, threshold_, 255, cv::THRESH_BINARY);
    g_sink = static_cast<std::uint64_t>(
        cv::connectedComponentsWithStats(binary_, labels_, stats_, centroids_, 8, CV_32S));
  }

  void contoursAndMoments(const ImageView& image) {
    cv::threshold(wrap(image), binary_, threshold_, 255, cv::THRESH_BINARY);
    cv::findContours(binary_, contours_, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
    double area = 0.0;
    for (const auto& contour : contours_) area += cv::moments(contour).m00;
    g_sink = static_cast<std::uint64_t>(area);
  }

 private:
  static cv::Mat wrap(const ImageView& image) {
    return cv::Mat(image.height_px, image.width_px, CV_8UC1, const_cast<std::uint8_t*>(image.data),
                   static_cast<std::size_t>(image.stride_bytes));
  }

  double threshold_;
  cv::Mat binary_, labels_, stats_, centroids_;
  std::vector<std::vector<cv::Point>> contours_;
};

SegmentComparison compareSegmentation(FrameRing& ring, const PerfOptions& options) {
  constexpr int kWidth = 1280, kHeight = 1024;
  // 4 markers and 4 glints: the 8 bright blobs of the figure.
  const int distinct = std::max(2, std::min(options.distinct_pairs, 16));
  sim::Simulator simulator(rigOfSize(kWidth, kHeight), GloveModel{}, sceneWith(4, distinct), brightGlints());
  std::vector<Image> frames, images;
  sim::FrameTruth truth;
  for (int i = 0; i < distinct; ++i) {
    simulator.render(i, images, truth);
    frames.insert(frames.end(), images.begin(), images.end());
  }
  SegmentComparison c;
  c.width_px = kWidth;
  c.height_px = kHeight;
  c.ring_frames = ring.layout(kWidth, kHeight);
  for (std::int64_t s = 0; s < c.ring_frames; ++s) ring.store(s, frames[static_cast<std::size_t>(s) % frames.size()]);
  c.has_avx2 = segmentKernelSupported(SegmentKernel::kAvx2);
  c.has_avx512 = segmentKernelSupported(SegmentKernel::kAvx512);

  const SegmentOptions segment_options;
  SegmentScratch scratch;
  std::vector<Blob> blobs;
  OpenCvBaselines opencv(segment_options.threshold);
  std::int64_t blob_count = 0, segmented = 0;

  // One pass of one method over the ring (every `stride`-th frame from `first`): each frame is
  // evicted by the time the pass comes back to it.
  const auto pass = [&](auto&& method, std::int64_t first, std::int64_t stride, std::vector<double>& all) {
    std::vector<double> samples;
    for (std::int64_t s = first; s < c.ring_frames; s += stride) {
      const ImageView view = ring.view(s);
      const double start = threadCpuMicroseconds();
      method(view);
      samples.push_back(threadCpuMicroseconds() - start);
    }
    all.insert(all.end(), samples.begin(), samples.end());
    return median(samples);
  };
  const auto kernel = [&](SegmentKernel k) {
    return [&, k](const ImageView& view) { segmentWith(k, view, segment_options, scratch, blobs); };
  };
  std::vector<double> floor_all, segment_all, scalar_all, avx2_all, avx512_all, ccws_all, contours_all;
  std::vector<double> floor_hot_all, segment_hot_all;
  const std::int64_t stride = std::max(1, options.opencv_stride);
  for (int r = 0; r < options.repeats; ++r) {
    std::cerr << "." << std::flush;
    const double floor_p50 = pass([](const ImageView& v) { g_sink = memoryRead(v); }, 0, 1, floor_all);
    const double segment_p50 = pass(
        [&](const ImageView& v) {
          segment(v, segment_options, scratch, blobs);
          blob_count += static_cast<std::int64_t>(blobs.size());
          ++segmented;
        },
        0, 1, segment_all);
    pass(kernel(SegmentKernel::kScalar), 0, 1, scalar_all);
    if (c.has_avx2) pass(kernel(SegmentKernel::kAvx2), 0, 1, avx2_all);
    if (c.has_avx512) pass(kernel(SegmentKernel::kAvx512), 0, 1, avx512_all);
    const std::int64_t first = r % stride;
    const double ccws_p50 = pass([&](const ImageView& v) { opencv.connectedComponents(v); }, first, stride, ccws_all);
    const double contours_p50 = pass([&](const ImageView& v) { opencv.contoursAndMoments(v); }, first, stride, contours_all);
    constexpr int kHotCalls = 200;
    for (int i = 0; i < kHotCalls; ++i) {
      const ImageView hot = frames[0].view();
      double start = threadCpuMicroseconds();
      g_sink = memoryRead(hot);
      floor_hot_all.push_back(threadCpuMicroseconds() - start);
      start = threadCpuMicroseconds();
      segment(hot, segment_options, scratch, blobs);
      segment_hot_all.push_back(threadCpuMicroseconds() - start);
    }
    c.vs_floor.push_back(ratio(segment_p50, floor_p50));
    c.speedup_vs_ccws.push_back(ratio(ccws_p50, segment_p50));
    c.speedup_vs_contours.push_back(ratio(contours_p50, segment_p50));
  }
  const SegmentKernelTrials& trials = scratch.kernel_trials;
  c.chosen_kernel = segmentKernelName(trials.next());
  // A single candidate is settled without a trial: no medians to report.
  if (trials.candidateCount() > 1) {
    for (int k = 0; k < trials.candidateCount(); ++k) {
      c.trial_median_us.emplace_back(segmentKernelName(trials.candidate(k)), 1e-3 * static_cast<double>(trials.medianNs(k)));
    }
  }
  c.floor = spreadOf(floor_all);
  c.segment = spreadOf(segment_all);
  c.segment_scalar = spreadOf(scalar_all);
  c.segment_avx2 = spreadOf(avx2_all);
  c.segment_avx512 = spreadOf(avx512_all);
  c.ccws = spreadOf(ccws_all);
  c.contours = spreadOf(contours_all);
  c.floor_hot = spreadOf(floor_hot_all);
  c.segment_hot = spreadOf(segment_hot_all);
  c.blobs_per_frame = segmented > 0 ? static_cast<double>(blob_count) / static_cast<double>(segmented) : 0.0;
  return c;
}

// ---------------------------------------------------------------------------------------------
// The full step on pairs.

struct PairSamples {
  std::vector<double> total, cpu, segment, candidates, match, filter, encode, matching, matching_prior,
      matching_reference, matching_prior_reference;
  std::int64_t prior_same_chain = 0;
};

/// A blob within this many pixels of a predicted marker's reprojection may be that marker: the
/// matcher's 3-D prior_gate (15 mm) at the rig's ≈ 1 m and f ≈ 1100 px is ≈ 16 px.
constexpr double kPriorGatePx = 20.0;

/// The host's own tail at the point where matching is timed: a chain of dependent
/// multiply-adds (no memory, no data-dependent branches) calibrated to the matching's median and
/// timed in the same clock right after it on every pair. What stretches its p99 beyond its p50
/// is the machine (interrupts, the hypervisor taking the vCPU away unseen by the guest's CPU-time
/// clock), not the code under test: the matching's p99 is read against it.
class HostTailReference {
 public:
  /// Pairs whose matching time sets the target before the reference starts.
  static constexpr int kCalibrationPairs = 63;

  void time(double matching_us, std::vector<double>& samples) {
    if (iterations_ == 0) {
      calibration_us_[static_cast<std::size_t>(calibrated_++)] = matching_us;
      if (calibrated_ == kCalibrationPairs) calibrate();
      return;
    }
    const double start = threadCpuMicroseconds();
    g_sink = static_cast<std::uint64_t>(run(iterations_));
    samples.push_back(threadCpuMicroseconds() - start);
  }

 private:
  static double run(std::int64_t iterations) {
    double x = 1.0;
    for (std::int64_t i = 0; i < iterations; ++i) x = x * 0.999999 + 1e-7;
    return x;
  }

  void calibrate() {
    const auto middle = calibration_us_.begin() + kCalibrationPairs / 2;
    std::nth_element(calibration_us_.begin(), middle, calibration_us_.end());
    // The loop's speed without interruptions: the fastest of a few timings of a long run.
    constexpr std::int64_t kProbeIterations = 200000;
    double fastest_us = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 5; ++k) {
      const double start = threadCpuMicroseconds();
      g_sink = static_cast<std::uint64_t>(run(kProbeIterations));
      fastest_us = std::min(fastest_us, threadCpuMicroseconds() - start);
    }
    iterations_ = std::max<std::int64_t>(
        1, static_cast<std::int64_t>(*middle / fastest_us * static_cast<double>(kProbeIterations)));
  }

  std::array<double, kCalibrationPairs> calibration_us_{};
  int calibrated_ = 0;
  std::int64_t iterations_ = 0;
};

/// Times matching alone (candidates + chain) on a step's undistorted points, with and without
/// the prediction, in thread CPU time: a few µs, which wall-clock preemption would swamp.
class MatchingTimer {
 public:
  MatchingTimer(const Rig& rig, const GloveModel& glove) : pair_(rig, 0, 1), glove_(glove) {}

  void time(const Reconstruction& r, const std::optional<MarkerSet>& predicted, PairSamples& samples) {
    const double start = threadCpuMicroseconds();
    // As the tracker searches when it has no prior: the pairings the matcher could place.
    findStereoCandidates(pair_, r.points[0], r.points[1], options_.reconstruction.epipolar,
                         candidateFocus(glove_, options_.reconstruction.matcher), stereo_, candidates_);
    g_sink = static_cast<std::uint64_t>(
        matchChain(glove_, candidates_, options_.reconstruction.matcher, std::nullopt, matcher_).foundCount());
    const double matching_us = threadCpuMicroseconds() - start;
    samples.matching.push_back(matching_us);
    reference_.time(matching_us, samples.matching_reference);
    if (!predicted) return;
    MarkerPrior prior;
    prior.positions = *predicted;
    prior.valid = {true, true, true, true};
    const double prior_start = threadCpuMicroseconds();
    findStereoCandidatesNearPrior(pair_, r.points[0], r.points[1], *predicted, kPriorGatePx,
                                  options_.reconstruction.epipolar, stereo_, candidates_);
    const ChainMatch chain = matchChain(glove_, candidates_, options_.reconstruction.matcher, prior, matcher_);
    const double prior_us = threadCpuMicroseconds() - prior_start;
    samples.matching_prior.push_back(prior_us);
    prior_reference_.time(prior_us, samples.matching_prior_reference);
    bool same = chain.full() && r.chain.full();
    for (int k = 0; same && k < kMarkerCount; ++k) {
      same = chain.positions[static_cast<size_t>(k)] == r.chain.positions[static_cast<size_t>(k)];
    }
    samples.prior_same_chain += same ? 1 : 0;
  }

 private:
  /// Built once, as a tracker would at setup.
  const StereoPairGeometry pair_;
  const GloveModel& glove_;
  const TrackerOptions options_;
  StereoScratch stereo_;
  MatcherScratch matcher_;
  std::vector<StereoCandidate> candidates_;
  HostTailReference reference_, prior_reference_;
};

PairRun runPairs(FrameRing& ring, int width, int height, int spurious, const PerfOptions& options) {
  PairRun run;
  run.width_px = width;
  run.height_px = height;
  run.spurious_per_image = spurious;
  // Pair k of the ring holds rendered pair bounce(k): 0 … P−1 … 1, 0 …, so the motion stays
  // continuous around the ring (it only reverses), and the ring is a whole number of bounces.
  const std::int64_t capacity = ring.layout(width, height) / 2;
  const int distinct = static_cast<int>(std::clamp<std::int64_t>(options.distinct_pairs, 2, capacity / 2 + 1));
  const std::int64_t period = 2 * (distinct - 1);
  run.ring_pairs = capacity / period * period;
  const auto bounce = [&](std::int64_t k) {
    const std::int64_t phase = k % period;
    return phase < distinct ? phase : period - phase;
  };

  const GloveModel glove;
  sim::Simulator simulator(rigOfSize(width, height), glove, sceneWith(spurious, distinct), brightGlints());
  std::vector<Image> images;
  sim::FrameTruth truth;
  for (int d = 0; d < distinct; ++d) {
    simulator.render(d, images, truth);
    for (std::int64_t k = 0; k < run.ring_pairs; ++k) {
      if (bounce(k) != d) continue;
      ring.store(2 * k, images[0]);
      ring.store(2 * k + 1, images[1]);
    }
  }
  const auto frame_period_ns = static_cast<TimeNs>(1e9 / simulator.spec().fps);

  Tracker tracker(simulator.rig(), glove);
  MatchingTimer matching_timer(simulator.rig(), glove);
  const SegmentOptions segment_options = TrackerOptions{}.reconstruction.segment;
  PairSegmenter pair_segmenter;
  std::vector<std::vector<Blob>> blobs(2);
  pose_t pose;
  std::vector<std::uint8_t> encoded(1 << 16);
  std::array<ImageView, 2> views;
  std::int64_t step_index = 0;  // continues over every pass: the tracker sees one long run
  std::int64_t full_chains = 0, blob_total = 0, tracked_steps = 0;

  const auto trackPass = [&](bool two_cores, std::int64_t pairs, PairSamples* samples) {
    for (std::int64_t k = 0; k < pairs; ++k, ++step_index) {
      views = {ring.view(2 * k), ring.view(2 * k + 1)};
      const TimeNs t = step_index * frame_period_ns;
      // The prior the tracker is about to use (it predicts the same way inside process()).
      const std::optional<MarkerSet> predicted =
          samples != nullptr && !two_cores ? tracker.filter().predictedMarkers(t) : std::nullopt;
      const double cpu_start = two_cores ? 0.0 : threadCpuMicroseconds();
      const auto start = Clock::now();
      const TrackStep* step = nullptr;
      if (two_cores) {
        pair_segmenter.segment(views[0], views[1], segment_options, blobs[0], blobs[1]);
        step = &tracker.processBlobs(t, blobs);
      } else {
        step = &tracker.process(t, views);
      }
      const auto tracked = Clock::now();
      toPose(*step, FrameMetadata{t, 0, step_index}, glove, pose);
      const int size = pose.getEncodedSize();
      if (size > 0 && static_cast<std::size_t>(size) <= encoded.size()) pose.encode(encoded.data(), 0, size);
      const auto done = Clock::now();
      if (samples == nullptr) continue;
      if (!two_cores) samples->cpu.push_back(threadCpuMicroseconds() - cpu_start);
      samples->total.push_back(microsecondsBetween(start, done));
      const Reconstruction& r = step->reconstruction;
      samples->segment.push_back(r.times.segment_us);  // 0 on two cores: segmented outside the tracker
      samples->candidates.push_back(r.times.candidates_us);
      samples->match.push_back(r.times.match_us);
      samples->filter.push_back(step->filter_us);
      samples->encode.push_back(microsecondsBetween(tracked, done));
      if (!two_cores) matching_timer.time(r, predicted, *samples);
      full_chains += r.chain.full() ? 1 : 0;
      blob_total += static_cast<std::int64_t>(r.blobs[0].size() + r.blobs[1].size());
      ++tracked_steps;
    }
  };
  PairSamples one, two;
  std::vector<double> floor_samples;
  // The filter locks on in the first pairs; they are not measured.
  trackPass(false, std::min<std::int64_t>(run.ring_pairs, 20), nullptr);
  for (int r = 0; r < options.repeats; ++r) {
    std::cerr << "." << std::flush;
    trackPass(false, run.ring_pairs, &one);
    for (std::int64_t k = 0; k < run.ring_pairs; ++k) {
      const auto start = Clock::now();
      g_sink = memoryRead(ring.view(2 * k)) + memoryRead(ring.view(2 * k + 1));
      floor_samples.push_back(microsecondsBetween(start, Clock::now()));
    }
    trackPass(true, run.ring_pairs, &two);
  }
  run.one_core = spreadOf(one.total);
  run.two_cores = spreadOf(two.total);
  run.floor_pair = spreadOf(floor_samples);
  run.segment = spreadOf(one.segment);
  run.candidates = spreadOf(one.candidates);
  run.match = spreadOf(one.match);
  run.filter = spreadOf(one.filter);
  run.encode = spreadOf(one.encode);
  run.one_core_cpu = spreadOf(one.cpu);
  run.matching = spreadOf(one.matching);
  run.matching_prior = spreadOf(one.matching_prior);
  run.matching_reference = spreadOf(one.matching_reference);
  run.matching_prior_reference = spreadOf(one.matching_prior_reference);
  run.prior_same_chain_fraction =
      one.matching_prior.empty() ? 0.0
                                 : static_cast<double>(one.prior_same_chain) / static_cast<double>(one.matching_prior.size());
  const double cpu_total_us = std::accumulate(one.cpu.begin(), one.cpu.end(), 0.0);
  run.pairs_per_s = cpu_total_us > 0 ? 1e6 * static_cast<double>(one.cpu.size()) / cpu_total_us : 0.0;
  run.full_chain_fraction = tracked_steps > 0 ? static_cast<double>(full_chains) / static_cast<double>(tracked_steps) : 0.0;
  run.blobs_per_image = tracked_steps > 0 ? static_cast<double>(blob_total) / (2.0 * static_cast<double>(tracked_steps)) : 0.0;
  run.worker_pairs = pair_segmenter.workerPairs();
  run.taken_back_pairs = pair_segmenter.takenBackPairs();
  return run;
}

// ---------------------------------------------------------------------------------------------
// Reports.

std::string number(double value, int decimals) {
  if (!std::isfinite(value)) return "null";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, value);
  return buffer;
}

std::string range(const std::vector<double>& values, int decimals) {
  if (values.empty()) return "";
  const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
  return number(*lo, decimals) + "–" + number(*hi, decimals);
}

double pairVsFloorP50(const PairRun& r) { return ratio(r.two_cores.p50_us, r.floor_pair.p50_us); }
/// The pair's p99 over the floor's median: the floor is what the machine can do, its own
/// tail is the noise of other jobs.
double pairVsFloorP99(const PairRun& r) { return ratio(r.two_cores.p99_us, r.floor_pair.p50_us); }

/// The table rows every output shares: label, then cells.
struct Row {
  std::string label;
  std::vector<std::string> cells;
};

std::string markdownTable(const std::vector<std::string>& header, const std::vector<Row>& rows) {
  std::ostringstream out;
  out << "|";
  for (const std::string& h : header) out << " " << h << " |";
  out << "\n|";
  for (std::size_t i = 0; i < header.size(); ++i) out << (i == 0 ? " --- |" : " ---: |");
  out << "\n";
  for (const Row& row : rows) {
    out << "| " << row.label << " |";
    for (const std::string& cell : row.cells) out << " " << cell << " |";
    out << "\n";
  }
  return out.str();
}

std::string trialsSentence(const SegmentComparison& c) {
  if (c.trial_median_us.empty()) return "segment() used the " + c.chosen_kernel + " kernel, the only candidate on this CPU.";
  std::string text = "segment() settled on the " + c.chosen_kernel + " kernel after timing";
  for (std::size_t k = 0; k < c.trial_median_us.size(); ++k) {
    text += (k == 0 ? " " : " and ") + c.trial_median_us[k].first + " (median " +
            number(c.trial_median_us[k].second, 1) + " µs)";
  }
  return text + " on its first " + std::to_string(c.trial_median_us.size() * SegmentKernelTrials::kTrialsPerKernel) +
         " cold frames, in turns (SegmentKernelTrials).";
}

std::vector<Row> segmentationRows(const SegmentComparison& c) {
  const auto row = [&](const std::string& name, const Spread& s) {
    return Row{name, {number(s.p50_us, 1), number(s.p99_us, 1), number(ratio(s.p50_us, c.floor.p50_us), 2),
                      number(ratio(s.p50_us, c.segment.p50_us), 1)}};
  };
  std::vector<Row> rows = {row("memory read (floor)", c.floor), row("segment() (settled on " + c.chosen_kernel + ")", c.segment),
                           row("segment(), scalar kernel", c.segment_scalar)};
  if (c.has_avx2) rows.push_back(row("segment(), AVX2 kernel", c.segment_avx2));
  if (c.has_avx512) rows.push_back(row("segment(), AVX-512 kernel", c.segment_avx512));
  rows.push_back(row("memory read, frame in cache", c.floor_hot));
  rows.push_back(row("segment(), frame in cache", c.segment_hot));
  rows.push_back(row("threshold + connectedComponentsWithStats", c.ccws));
  rows.push_back(row("threshold + findContours + moments", c.contours));
  return rows;
}

const std::vector<std::string> kSegmentationHeader = {"method (cold 1280 × 1024)", "CPU p50 µs", "CPU p99 µs",
                                                      "p50 ÷ floor", "p50 ÷ segment()"};

Row pairRow(const std::string& label, const PairRun& r) {
  return {label,
          {number(r.blobs_per_image, 1), number(r.floor_pair.p50_us, 0), number(r.segment.p50_us, 0),
           number(r.one_core.p50_us, 0), number(r.one_core.p99_us, 0), number(r.one_core_cpu.p99_us, 0),
           number(r.two_cores.p50_us, 0),
           number(r.two_cores.p99_us, 0), number(pairVsFloorP50(r), 2), number(pairVsFloorP99(r), 2),
           number(r.pairs_per_s, 0), number(100.0 * r.full_chain_fraction, 1), number(r.matching.p50_us, 1),
           number(r.matching.p99_us, 1), number(r.matching_prior.p99_us, 1)}};
}

const std::vector<std::string> kPairHeader = {
    "pair", "blobs/img", "floor µs", "segment µs", "1 core p50", "1 core p99", "1 core CPU p99", "2 cores p50",
    "2 cores p99", "p50 ÷ floor", "p99 ÷ floor", "pairs/s (1 core)", "full chain %",
    "match CPU p50", "match CPU p99", "match + prior CPU p99"};

std::string resolutionLabel(const PairRun& r) {
  return std::to_string(r.width_px) + " × " + std::to_string(r.height_px) + ", " +
         std::to_string(r.spurious_per_image) + " spurious";
}

std::string stagesLine(const PairRun& r) {
  return "Pair at " + resolutionLabel(r) + ", one core, p50 / p99 µs: segmentation of both images " +
         number(r.segment.p50_us, 0) + " / " + number(r.segment.p99_us, 0) + ", undistortion + epipolar candidates " +
         number(r.candidates.p50_us, 1) + " / " + number(r.candidates.p99_us, 1) + ", chain matching " +
         number(r.match.p50_us, 1) + " / " + number(r.match.p99_us, 1) + ", filter " + number(r.filter.p50_us, 1) +
         " / " + number(r.filter.p99_us, 1) + ", toPose + encode " + number(r.encode.p50_us, 1) + " / " +
         number(r.encode.p99_us, 1) + ". Two cores: image 1 went to the worker in " +
         std::to_string(r.worker_pairs) + " pairs, was taken back in " + std::to_string(r.taken_back_pairs) + ".";
}

/// The clutter table's run with `spurious` blobs per image (nullptr without the tables).
const PairRun* clutterRun(const PerfResult& r, int spurious) {
  for (const PairRun& run : r.by_clutter) {
    if (run.spurious_per_image == spurious) return &run;
  }
  return nullptr;
}

/// The p99 of one of the clutter run's spreads (matching, matching_prior, their references).
double clutterP99(const PerfResult& r, int spurious, Spread PairRun::*spread) {
  const PairRun* run = clutterRun(r, spurious);
  return run == nullptr ? std::numeric_limits<double>::quiet_NaN() : (run->*spread).p99_us;
}

double matchingP99(const PerfResult& r, int spurious, bool with_prior) {
  return clutterP99(r, spurious, with_prior ? &PairRun::matching_prior : &PairRun::matching);
}

double matchingReferenceP99(const PerfResult& r, int spurious, bool with_prior) {
  return clutterP99(r, spurious, with_prior ? &PairRun::matching_prior_reference : &PairRun::matching_reference);
}

/// The matching's tail beside the host's, per clutter level: HostTailReference.
std::string hostTailLine(const PerfResult& r) {
  if (r.by_clutter.empty()) return "";
  std::ostringstream out;
  out << "Host tail at the same point of each pair (a register-only loop calibrated to the matching's median, "
         "timed right after it in the same clock), matching p50 / p99 against the loop's p50 / p99, µs:";
  const auto against = [&](const Spread& matching, const Spread& reference) {
    out << number(matching.p50_us, 1) << " / " << number(matching.p99_us, 1) << " against "
        << number(reference.p50_us, 1) << " / " << number(reference.p99_us, 1);
  };
  for (const PairRun& run : r.by_clutter) {
    out << (&run == &r.by_clutter.front() ? " " : "; ") << run.spurious_per_image << " spurious ";
    against(run.matching, run.matching_reference);
  }
  if (const PairRun* run = clutterRun(r, 50)) {
    out << "; 50 spurious with the prior ";
    against(run->matching_prior, run->matching_prior_reference);
  }
  out << ". Where the two p99s are alike, the tail is the machine's, not the matcher's.";
  return out.str();
}

std::string goalsLine(const PerfResult& r) {
  const PerfGoals g;
  const SegmentComparison& c = r.segmentation;
  const auto mark = [](bool met) { return met ? "met" : "NOT met"; };
  std::ostringstream out;
  out << "Goals (issue 7): segmentation ≤ " << g.segment_vs_floor << "× floor: " << number(median(c.vs_floor), 2)
      << " (" << mark(median(c.vs_floor) <= g.segment_vs_floor) << "); ≥ " << g.speedup_vs_ccws << "× ccws: "
      << number(median(c.speedup_vs_ccws), 1) << " (" << mark(median(c.speedup_vs_ccws) >= g.speedup_vs_ccws)
      << "); ≥ " << g.speedup_vs_contours << "× contours: " << number(median(c.speedup_vs_contours), 1) << " ("
      << mark(median(c.speedup_vs_contours) >= g.speedup_vs_contours) << "); pair p50 ≤ " << g.pair_vs_floor_p50
      << "× floor: " << number(pairVsFloorP50(r.pair), 2) << " (" << mark(pairVsFloorP50(r.pair) <= g.pair_vs_floor_p50)
      << "); pair p99 ≤ " << g.pair_vs_floor_p99 << "× floor: " << number(pairVsFloorP99(r.pair), 2) << " ("
      << mark(pairVsFloorP99(r.pair) <= g.pair_vs_floor_p99) << "); ≥ " << g.pairs_per_s_1280
      << " pairs/s at 1280 × 1024: " << number(r.pair.pairs_per_s, 0) << " ("
      << mark(r.pair.pairs_per_s >= g.pairs_per_s_1280) << "); ≥ " << g.pairs_per_s_640 << " at 640 × 480: "
      << number(r.pair_640.pairs_per_s, 0) << " (" << mark(r.pair_640.pairs_per_s >= g.pairs_per_s_640) << ")";
  if (!r.by_clutter.empty()) {
    const double m50 = matchingP99(r, 50, false), m50_prior = matchingP99(r, 50, true), m200 = matchingP99(r, 200, false);
    out << "; matching (candidates + chain, CPU p99) ≤ " << g.match50_p99_us << " µs at 50 spurious: " << number(m50, 1)
        << " (" << mark(m50 <= g.match50_p99_us) << "), ≤ " << g.match50_prior_p99_us << " µs with the prior: "
        << number(m50_prior, 1) << " (" << mark(m50_prior <= g.match50_prior_p99_us) << "), ≤ " << g.match200_p99_us
        << " µs at 200: " << number(m200, 1) << " (" << mark(m200 <= g.match200_p99_us) << ")";
  }
  out << ".";
  return out.str();
}

/// What the table and the Markdown both end with: the stages, the host's tail, the goals.
std::string closingLines(const PerfResult& r) {
  std::string text = stagesLine(r.pair) + "\n\n";
  if (!r.by_clutter.empty()) text += hostTailLine(r) + "\n\n";
  return text + goalsLine(r) + "\n";
}

std::string plainTable(const std::vector<std::string>& header, const std::vector<Row>& rows) {
  std::vector<std::size_t> widths(header.size());
  for (std::size_t i = 0; i < header.size(); ++i) widths[i] = header[i].size();
  for (const Row& row : rows) {
    widths[0] = std::max(widths[0], row.label.size());
    for (std::size_t i = 0; i < row.cells.size(); ++i) widths[i + 1] = std::max(widths[i + 1], row.cells[i].size());
  }
  std::ostringstream out;
  const auto line = [&](const std::string& first, const std::vector<std::string>& cells) {
    out << first << std::string(widths[0] - first.size() + 2, ' ');
    for (std::size_t i = 0; i < cells.size(); ++i) out << std::string(widths[i + 1] - cells[i].size() + 2, ' ') << cells[i];
    out << "\n";
  };
  line(header[0], std::vector<std::string>(header.begin() + 1, header.end()));
  for (const Row& row : rows) line(row.label, row.cells);
  return out.str();
}

std::vector<Row> pairRows(const std::vector<PairRun>& runs) {
  std::vector<Row> rows;
  for (const PairRun& r : runs) rows.push_back(pairRow(resolutionLabel(r), r));
  return rows;
}

std::string jsonPair(const PairRun& r) {
  std::ostringstream out;
  out << "{\"width_px\": " << r.width_px << ", \"height_px\": " << r.height_px
      << ", \"spurious_per_image\": " << r.spurious_per_image << ", \"ring_pairs\": " << r.ring_pairs
      << ", \"blobs_per_image\": " << number(r.blobs_per_image, 2)
      << ", \"full_chain_fraction\": " << number(r.full_chain_fraction, 4)
      << ", \"floor_pair_p50_us\": " << number(r.floor_pair.p50_us, 2)
      << ", \"one_core_p50_us\": " << number(r.one_core.p50_us, 2) << ", \"one_core_p99_us\": " << number(r.one_core.p99_us, 2)
      << ", \"one_core_cpu_p50_us\": " << number(r.one_core_cpu.p50_us, 2) << ", \"one_core_cpu_p99_us\": " << number(r.one_core_cpu.p99_us, 2)
      << ", \"two_cores_p50_us\": " << number(r.two_cores.p50_us, 2) << ", \"two_cores_p99_us\": " << number(r.two_cores.p99_us, 2)
      << ", \"segment_p50_us\": " << number(r.segment.p50_us, 2) << ", \"candidates_p50_us\": " << number(r.candidates.p50_us, 2)
      << ", \"match_p50_us\": " << number(r.match.p50_us, 2) << ", \"match_p99_us\": " << number(r.match.p99_us, 2)
      << ", \"filter_p50_us\": " << number(r.filter.p50_us, 2) << ", \"encode_p50_us\": " << number(r.encode.p50_us, 2)
      << ", \"matching_p50_us\": " << number(r.matching.p50_us, 2) << ", \"matching_p99_us\": " << number(r.matching.p99_us, 2)
      << ", \"matching_prior_p50_us\": " << number(r.matching_prior.p50_us, 2)
      << ", \"matching_prior_p99_us\": " << number(r.matching_prior.p99_us, 2)
      << ", \"matching_reference_p50_us\": " << number(r.matching_reference.p50_us, 2)
      << ", \"matching_reference_p99_us\": " << number(r.matching_reference.p99_us, 2)
      << ", \"matching_prior_reference_p50_us\": " << number(r.matching_prior_reference.p50_us, 2)
      << ", \"matching_prior_reference_p99_us\": " << number(r.matching_prior_reference.p99_us, 2)
      << ", \"prior_same_chain_fraction\": " << number(r.prior_same_chain_fraction, 4)
      << ", \"pairs_per_s\": " << number(r.pairs_per_s, 1) << "}";
  return out.str();
}

}  // namespace

PerfResult runPerf(const PerfOptions& options) {
  if (!(options.ring_mib >= 0.0 && options.ring_mib <= 65536.0))
    throw InputError("command line", "--ring-mib", number(options.ring_mib, 1), "must be in [0, 65536]");
  if (options.repeats < 1 || options.repeats > 100)
    throw InputError("command line", "--repeats", std::to_string(options.repeats), "must be in [1, 100]");
  if (options.distinct_pairs < 2 || options.distinct_pairs > 10000)
    throw InputError("command line", "--distinct-pairs", std::to_string(options.distinct_pairs), "must be in [2, 10000]");
  if (options.opencv_stride < 1)
    throw InputError("command line", "--opencv-stride", std::to_string(options.opencv_stride), "must be at least 1");
  cv::setNumThreads(1);  // the baselines are single-threaded, as segment() is

  PerfResult result;
  result.options = options;
  result.llc_bytes = lastLevelCacheBytes();
  // Without a cache size from sysfs, 256 MiB still exceeds any last-level cache of this class.
  const std::int64_t default_ring = result.llc_bytes > 0 ? 4 * result.llc_bytes : std::int64_t{256} << 20;
  result.ring_bytes = options.ring_mib > 0.0 ? static_cast<std::int64_t>(options.ring_mib * 1024.0 * 1024.0) : default_ring;
  // At least one bounce of two pairs of the largest frames.
  result.ring_bytes = std::max<std::int64_t>(result.ring_bytes, 4 * 2048 * 2048 * 2);
  double load[1] = {0.0};
  if (getloadavg(load, 1) == 1) result.load_average_1min = load[0];

  FrameRing ring(result.ring_bytes);
  std::cerr << "perf: ring " << (result.ring_bytes >> 20) << " MiB (last-level cache " << (result.llc_bytes >> 20)
            << " MiB), segmentation " << std::flush;
  result.segmentation = compareSegmentation(ring, options);
  result.kernel = result.segmentation.chosen_kernel;
  std::cerr << " pairs 1280 × 1024 " << std::flush;
  result.pair = runPairs(ring, 1280, 1024, 20, options);
  std::cerr << " 640 × 480 " << std::flush;
  result.pair_640 = runPairs(ring, 640, 480, 20, options);
  if (options.tables) {
    std::cerr << " 2048 × 2048 " << std::flush;
    result.by_resolution = {result.pair_640, result.pair, runPairs(ring, 2048, 2048, 20, options)};
    result.by_clutter.push_back(runPairs(ring, 1280, 1024, 0, options));
    result.by_clutter.push_back(result.pair);
    for (const int spurious : {50, 200}) {
      std::cerr << " " << spurious << " spurious " << std::flush;
      result.by_clutter.push_back(runPairs(ring, 1280, 1024, spurious, options));
    }
  }
  std::cerr << " done\n";
  return result;
}

std::string perfTable(const PerfResult& r) {
  std::ostringstream out;
  out << trialsSentence(r.segmentation) << "\n"
      << plainTable(kSegmentationHeader, segmentationRows(r.segmentation)) << "\n"
      << plainTable(kPairHeader, pairRows(r.by_resolution.empty() ? std::vector<PairRun>{r.pair_640, r.pair}
                                                                   : r.by_resolution));
  if (!r.by_clutter.empty()) out << "\n" << plainTable(kPairHeader, pairRows(r.by_clutter));
  out << "\n" << closingLines(r);
  return out.str();
}

std::string perfJson(const PerfResult& r, const std::string& machine) {
  const SegmentComparison& c = r.segmentation;
  const PerfGoals g;
  std::ostringstream out;
  const auto spread = [&](const std::vector<double>& values) {
    if (values.empty()) return std::string("[]");
    const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
    return "[" + number(*lo, 4) + ", " + number(*hi, 4) + "]";
  };
  const auto list = [&](const std::vector<PairRun>& runs) {
    std::string text = "[";
    for (std::size_t i = 0; i < runs.size(); ++i) text += (i ? ",\n    " : "\n    ") + jsonPair(runs[i]);
    return text + (runs.empty() ? "]" : "\n  ]");
  };
  out << "{\n"
      << "  \"machine\": \"" << machine << "\",\n"
      << "  \"load_average_1min\": " << number(r.load_average_1min, 2) << ",\n"
      << "  \"llc_bytes\": " << r.llc_bytes << ",\n"
      << "  \"ring_bytes\": " << r.ring_bytes << ",\n"
      << "  \"repeats\": " << r.options.repeats << ",\n"
      << "  \"kernel\": \"" << r.kernel << "\",\n"
      << "  \"kernel_trials_median_us\": {" << [&] {
           std::string text;
           for (const auto& [name, us] : c.trial_median_us) text += (text.empty() ? "\"" : ", \"") + name + "\": " + number(us, 2);
           return text;
         }() << "},\n"
      << "  \"blobs_per_frame\": " << number(c.blobs_per_frame, 2) << ",\n"
      << "  \"floor_us\": " << number(c.floor.p50_us, 2) << ",\n"
      << "  \"segment_us\": " << number(c.segment.p50_us, 2) << ",\n"
      << "  \"segment_scalar_us\": " << number(c.segment_scalar.p50_us, 2) << ",\n"
      << (c.has_avx2 ? "  \"segment_avx2_us\": " + number(c.segment_avx2.p50_us, 2) + ",\n" : "")
      << (c.has_avx512 ? "  \"segment_avx512_us\": " + number(c.segment_avx512.p50_us, 2) + ",\n" : "")
      << "  \"ccws_us\": " << number(c.ccws.p50_us, 2) << ",\n"
      << "  \"contours_us\": " << number(c.contours.p50_us, 2) << ",\n"
      << "  \"segment_vs_floor\": " << number(median(c.vs_floor), 4) << ",\n"
      << "  \"segment_vs_floor_range\": " << spread(c.vs_floor) << ",\n"
      << "  \"segment_speedup_vs_ccws\": " << number(median(c.speedup_vs_ccws), 4) << ",\n"
      << "  \"segment_speedup_vs_ccws_range\": " << spread(c.speedup_vs_ccws) << ",\n"
      << "  \"segment_speedup_vs_contours\": " << number(median(c.speedup_vs_contours), 4) << ",\n"
      << "  \"segment_speedup_vs_contours_range\": " << spread(c.speedup_vs_contours) << ",\n"
      << "  \"floor_pair_us\": " << number(r.pair.floor_pair.p50_us, 2) << ",\n"
      << "  \"pair_p50_us\": " << number(r.pair.two_cores.p50_us, 2) << ",\n"
      << "  \"pair_p99_us\": " << number(r.pair.two_cores.p99_us, 2) << ",\n"
      << "  \"pair_vs_floor_p50\": " << number(pairVsFloorP50(r.pair), 4) << ",\n"
      << "  \"pair_vs_floor_p99\": " << number(pairVsFloorP99(r.pair), 4) << ",\n"
      << "  \"pair_1core_p50_us\": " << number(r.pair.one_core.p50_us, 2) << ",\n"
      << "  \"pair_1core_p99_us\": " << number(r.pair.one_core.p99_us, 2) << ",\n"
      << "  \"pair_1core_cpu_p50_us\": " << number(r.pair.one_core_cpu.p50_us, 2) << ",\n"
      << "  \"pair_1core_cpu_p99_us\": " << number(r.pair.one_core_cpu.p99_us, 2) << ",\n"
      << "  \"pair_cpu_vs_floor_p99\": " << number(ratio(r.pair.one_core_cpu.p99_us, r.pair.floor_pair.p50_us), 4) << ",\n"
      << "  \"segment_hot_us\": " << number(c.segment_hot.p50_us, 2) << ",\n"
      << "  \"floor_hot_us\": " << number(c.floor_hot.p50_us, 2) << ",\n"
      << "  \"pairs_per_s_1280\": " << number(r.pair.pairs_per_s, 1) << ",\n"
      << "  \"pairs_per_s_640\": " << number(r.pair_640.pairs_per_s, 1) << ",\n"
      << "  \"match50_p99_us\": " << number(matchingP99(r, 50, false), 2) << ",\n"
      << "  \"match50_prior_p99_us\": " << number(matchingP99(r, 50, true), 2) << ",\n"
      << "  \"match200_p99_us\": " << number(matchingP99(r, 200, false), 2) << ",\n"
      << "  \"match50_reference_p99_us\": " << number(matchingReferenceP99(r, 50, false), 2) << ",\n"
      << "  \"match50_prior_reference_p99_us\": " << number(matchingReferenceP99(r, 50, true), 2) << ",\n"
      << "  \"match200_reference_p99_us\": " << number(matchingReferenceP99(r, 200, false), 2) << ",\n"
      << "  \"pair\": " << jsonPair(r.pair) << ",\n"
      << "  \"pair_640\": " << jsonPair(r.pair_640) << ",\n"
      << "  \"by_resolution\": " << list(r.by_resolution) << ",\n"
      << "  \"by_clutter\": " << list(r.by_clutter) << ",\n"
      << "  \"goals\": {\"segment_vs_floor\": " << g.segment_vs_floor << ", \"segment_speedup_vs_ccws\": "
      << g.speedup_vs_ccws << ", \"segment_speedup_vs_contours\": " << g.speedup_vs_contours
      << ", \"pair_vs_floor_p50\": " << g.pair_vs_floor_p50 << ", \"pair_vs_floor_p99\": " << g.pair_vs_floor_p99
      << ", \"pairs_per_s_1280\": " << g.pairs_per_s_1280 << ", \"pairs_per_s_640\": " << g.pairs_per_s_640
      << ", \"match50_p99_us\": " << g.match50_p99_us << ", \"match50_prior_p99_us\": " << g.match50_prior_p99_us
      << ", \"match200_p99_us\": " << g.match200_p99_us << "}\n"
      << "}\n";
  return out.str();
}

std::string perfMarkdown(const PerfResult& r) {
  const SegmentComparison& c = r.segmentation;
  std::ostringstream out;
  out << "`fingertrack-bench perf` (docs/segmentation.md): cold frames, taken round-robin from a ring of "
      << (r.ring_bytes >> 20) << " MiB (4 × the last-level cache of " << (r.llc_bytes >> 20)
      << " MiB that sysfs reports), " << r.options.repeats
      << " passes per method; the OpenCV baselines single-threaded, on every " << r.options.opencv_stride
      << "th frame. The floor is one AVX2 read of every pixel. Single frames are timed in the thread's CPU time "
         "(cache-miss stalls count, preemption by other jobs does not: a 6 ms OpenCV call is preempted on a busy "
         "machine far more often than a 0.1 ms one). Ratios are medians of the per-pass ratios (range in "
         "brackets). Load average (1 min) at the start: "
      << number(r.load_average_1min, 2) << ", on a machine shared with other jobs.\n\n"
      << "Segmentation of one 1280 × 1024 frame (simulated, 4 markers + 4 glints, " << number(c.blobs_per_frame, 1)
      << " blobs found per frame): " << number(median(c.vs_floor), 2) << "× the memory read ["
      << range(c.vs_floor, 2) << "], " << number(median(c.speedup_vs_ccws), 1)
      << "× faster than `threshold` + `connectedComponentsWithStats` [" << range(c.speedup_vs_ccws, 1) << "], "
      << number(median(c.speedup_vs_contours), 1) << "× faster than `threshold` + `findContours` + `moments` ["
      << range(c.speedup_vs_contours, 1) << "]. " << trialsSentence(c) << "\n\n"
      << markdownTable(kSegmentationHeader, segmentationRows(c)) << "\n"
      << "Full stereo pair (both images segmented, candidates, chain matching, filter, `toPose` + `encode`), "
         "simulated `slow` scenario with glints bright enough to be blobs, times in µs (wall clock unless \"CPU\": "
         "the tracking thread's CPU time, which leaves out preemption by other jobs). \"2 cores\": image 1 "
         "segmented on PairSegmenter's worker thread; \"÷ floor\" is the 2-core pair over the median memory read "
         "of both images; pairs/s is per second of the thread's CPU time on one core.\n\n"
      << markdownTable(kPairHeader, pairRows(r.by_resolution.empty() ? std::vector<PairRun>{r.pair_640, r.pair}
                                                                      : r.by_resolution));
  if (!r.by_clutter.empty()) out << "\n" << markdownTable(kPairHeader, pairRows(r.by_clutter));
  out << "\n" << closingLines(r);
  return out.str();
}

}  // namespace fingertrack::bench
