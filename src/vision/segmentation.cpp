#include "fingertrack/vision/segmentation.hpp"

#include "fingertrack/vision/segmentation_kernels.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace fingertrack {

Violations SegmentOptions::validate() const {
  Checks checks;
  checks.inRange("threshold", threshold, 0, 254)
      .atLeast("min_area_px", min_area_px, 1)
      .require(max_area_px >= min_area_px, "max_area_px", formatValue(max_area_px),
               "must be >= min_area_px (" + formatValue(min_area_px) + ")")
      .finite("max_elongation", max_elongation)
      .atLeast("max_elongation", max_elongation, 1.0)
      .finite("min_fill", min_fill)
      .require(min_fill > 0.0 && min_fill <= 1.0, "min_fill", formatValue(min_fill),
               "must be in (0, 1]");
  return checks.take();
}

namespace {

constexpr std::uint64_t kLowSevenBits = 0x7f7f7f7f7f7f7f7fULL;
constexpr std::uint64_t kHighBits = 0x8080808080808080ULL;
constexpr std::uint64_t kOnes = 0x0101010101010101ULL;

/// Answers "which bytes of a word exceed the threshold" exactly, without SIMD instructions. Adding (127 − t mod 128) to the low seven
/// bits of each byte cannot carry into the next byte, and sets the byte's high bit exactly when
/// those low bits exceed t mod 128; the byte's own high bit then decides whether that suffices
/// (t ≥ 128) or is itself enough (t < 128).
class BrightByteMask {
 public:
  explicit BrightByteMask(int threshold)
      : add_(static_cast<std::uint64_t>(127 - (threshold & 0x7f)) * kOnes),
        high_threshold_(threshold >= 128) {}

  std::uint64_t operator()(std::uint64_t word) const {
    const std::uint64_t low_exceeds = (word & kLowSevenBits) + add_;
    return (high_threshold_ ? (low_exceeds & word) : (low_exceeds | word)) & kHighBits;
  }

 private:
  std::uint64_t add_;
  bool high_threshold_;
};

/// Packs the high bit of each byte of a word (a BrightByteMask result) into eight bits, the
/// lowest-addressed byte into bit 0. Each flag at bit 8i + 7 is shifted to 8i, then the multiply
/// moves it to bit 56 + i; no two partial products land on the same bit, so nothing carries.
std::uint64_t packFlags(std::uint64_t flagged) {
  return ((flagged >> 7) * 0x0102040810204080ULL) >> 56;
}

/// Turns bit masks of bright pixels (bit i = pixel base + i) into runs of one row, a run open
/// across mask boundaries carried from one mask to the next.
class RunAppender {
 public:
  RunAppender(SegmentScratch& s, int y) : s_(s), y_(y) {}

  void feed(std::uint64_t bright, int base) {
    if (open_start_ >= 0) {
      const std::uint64_t dark = ~bright;
      if (dark == 0) return;
      const int end = std::countr_zero(dark);
      add(open_start_, base + end - 1);
      open_start_ = -1;
      bright &= ~0ULL << end;  // end < 64: dark has a set bit
    }
    while (bright != 0) {
      const int start = std::countr_zero(bright);
      const std::uint64_t dark = ~bright & (~0ULL << start);
      if (dark == 0) {
        open_start_ = base + start;
        return;
      }
      const int end = std::countr_zero(dark);
      add(base + start, base + end - 1);
      bright &= ~0ULL << end;
    }
  }

  /// Pixels from x on are dark (or past the row's end).
  void closeBefore(int x) {
    if (open_start_ >= 0) {
      add(open_start_, x - 1);
      open_start_ = -1;
    }
  }

 private:
  void add(int start, int end) {
    s_.run_start.push_back(start);
    s_.run_end.push_back(end);
    s_.run_row.push_back(y_);
    const int index = static_cast<int>(s_.parent.size());
    s_.parent.push_back(index);
  }

  SegmentScratch& s_;
  int y_;
  int open_start_ = -1;
};

/// Bright mask of fewer than 64 pixels, one at a time (the rows' tails of the scalar and AVX2
/// kernels).
std::uint64_t tailMask(const std::uint8_t* pixels, int count, int threshold) {
  std::uint64_t bright = 0;
  for (int i = 0; i < count; ++i) {
    bright |= static_cast<std::uint64_t>(pixels[i] > threshold) << i;
  }
  return bright;
}

constexpr int kMaskPixels = 64;

/// Appends the runs of pixels brighter than `threshold` in one row, scanning 64 pixels per mask.
using RowScanner = void (*)(const std::uint8_t* row, int width, int y, int threshold,
                            SegmentScratch& s);

/// Portable kernel: eight words per mask; the flags of all eight are ORed first so that a dark
/// stretch costs one test per 64 pixels.
void scanRowScalar(const std::uint8_t* row, int width, int y, int threshold, SegmentScratch& s) {
  const BrightByteMask mask(threshold);
  RunAppender runs(s, y);
  int x = 0;
  for (; x + kMaskPixels <= width; x += kMaskPixels) {
    std::uint64_t flags[8];
    std::uint64_t any = 0;
    for (int k = 0; k < 8; ++k) {
      std::uint64_t word;
      std::memcpy(&word, row + x + 8 * k, sizeof word);
      flags[k] = mask(word);
      any |= flags[k];
    }
    if (any == 0) {
      runs.closeBefore(x);
      continue;
    }
    std::uint64_t bright = 0;
    if constexpr (std::endian::native == std::endian::little) {
      for (int k = 0; k < 8; ++k) bright |= packFlags(flags[k]) << (8 * k);
    } else {
      bright = tailMask(row + x, kMaskPixels, threshold);
    }
    runs.feed(bright, x);
  }
  if (x < width) runs.feed(tailMask(row + x, width - x, threshold), x);
  runs.closeBefore(width);
}

#if defined(__x86_64__) || defined(__i386__)
#define FT_SEGMENT_X86 1

__attribute__((target("avx2"))) inline __m256i loadAvx2(const std::uint8_t* p) {
  return _mm256_loadu_si256(reinterpret_cast<const __m256i*>(p));
}

/// v > t as a bit mask, for t ≤ 254: max(v, t + 1) == v.
__attribute__((target("avx2"))) inline std::uint64_t brightMaskAvx2(__m256i low, __m256i high,
                                                                     __m256i above) {
  const auto low_bits = static_cast<std::uint32_t>(
      _mm256_movemask_epi8(_mm256_cmpeq_epi8(_mm256_max_epu8(low, above), low)));
  const auto high_bits = static_cast<std::uint32_t>(
      _mm256_movemask_epi8(_mm256_cmpeq_epi8(_mm256_max_epu8(high, above), high)));
  return static_cast<std::uint64_t>(low_bits) | (static_cast<std::uint64_t>(high_bits) << 32);
}

/// 128 pixels per step: the byte-wise maximum of four vectors is tested against the threshold
/// with one saturating subtraction, so a dark step costs four loads and five cheap operations.
__attribute__((target("avx2"))) void scanRowAvx2(const std::uint8_t* row, int width, int y,
                                                 int threshold, SegmentScratch& s) {
  const __m256i at = _mm256_set1_epi8(static_cast<char>(threshold));
  const __m256i above = _mm256_set1_epi8(static_cast<char>(threshold + 1));
  RunAppender runs(s, y);
  int x = 0;
  for (; x + 2 * kMaskPixels <= width; x += 2 * kMaskPixels) {
    const __m256i v0 = loadAvx2(row + x), v1 = loadAvx2(row + x + 32);
    const __m256i v2 = loadAvx2(row + x + 64), v3 = loadAvx2(row + x + 96);
    const __m256i peak = _mm256_max_epu8(_mm256_max_epu8(v0, v1), _mm256_max_epu8(v2, v3));
    const __m256i excess = _mm256_subs_epu8(peak, at);
    if (_mm256_testz_si256(excess, excess)) {
      runs.closeBefore(x);
      continue;
    }
    runs.feed(brightMaskAvx2(v0, v1, above), x);
    runs.feed(brightMaskAvx2(v2, v3, above), x + kMaskPixels);
  }
  if (x + kMaskPixels <= width) {
    runs.feed(brightMaskAvx2(loadAvx2(row + x), loadAvx2(row + x + 32), above), x);
    x += kMaskPixels;
  }
  if (x < width) runs.feed(tailMask(row + x, width - x, threshold), x);
  runs.closeBefore(width);
}

/// As the AVX2 kernel with 64-byte vectors, whose compare yields the bit mask directly; the
/// row's tail is one masked load (masked-out bytes are never read, so it cannot fault).
__attribute__((target("avx512f,avx512bw"))) void scanRowAvx512(const std::uint8_t* row, int width,
                                                               int y, int threshold,
                                                               SegmentScratch& s) {
  const __m512i at = _mm512_set1_epi8(static_cast<char>(threshold));
  RunAppender runs(s, y);
  int x = 0;
  for (; x + 2 * kMaskPixels <= width; x += 2 * kMaskPixels) {
    const __m512i v0 = _mm512_loadu_si512(row + x);
    const __m512i v1 = _mm512_loadu_si512(row + x + kMaskPixels);
    const __m512i peak = _mm512_max_epu8(v0, v1);
    if (_mm512_cmpgt_epu8_mask(peak, at) == 0) {
      runs.closeBefore(x);
      continue;
    }
    runs.feed(_mm512_cmpgt_epu8_mask(v0, at), x);
    runs.feed(_mm512_cmpgt_epu8_mask(v1, at), x + kMaskPixels);
  }
  if (x + kMaskPixels <= width) {
    runs.feed(_mm512_cmpgt_epu8_mask(_mm512_loadu_si512(row + x), at), x);
    x += kMaskPixels;
  }
  if (x < width) {
    const __mmask64 valid = (1ULL << (width - x)) - 1;  // width − x < 64
    runs.feed(_mm512_mask_cmpgt_epu8_mask(valid, _mm512_maskz_loadu_epi8(valid, row + x), at), x);
  }
  runs.closeBefore(width);
}
#endif

/// Rows are fetched this far ahead of the scan: the hardware prefetcher restarts at every 4 KiB
/// page, and an explicit prefetch keeps DRAM busy across those restarts (measured: a few per cent
/// for the SIMD kernels, a third of the time for the scalar one on cold frames).
constexpr int kPrefetchRows = 4;

RowScanner rowScanner(SegmentKernel kernel) {
  switch (kernel) {
#ifdef FT_SEGMENT_X86
    case SegmentKernel::kAvx2:
      return scanRowAvx2;
    case SegmentKernel::kAvx512:
      return scanRowAvx512;
#endif
    default:
      return scanRowScalar;
  }
}

int findRoot(std::vector<int>& parent, int i) {
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];  // path halving keeps later finds short
    i = parent[i];
  }
  return i;
}

/// Linking the later root under the earlier one keeps every root the first run of its
/// component in raster order, which gives the output its deterministic order for free.
void unite(std::vector<int>& parent, int a, int b) {
  a = findRoot(parent, a);
  b = findRoot(parent, b);
  if (a == b) return;
  if (a < b) {
    parent[b] = a;
  } else {
    parent[a] = b;
  }
}

/// Unites each run of the current row with every run of the previous row it touches,
/// diagonals included (8-connectivity): runs [s, e] and [ps, pe] touch when ps ≤ e+1 and pe ≥ s−1.
void connectToPreviousRow(SegmentScratch& s, int previous_begin, int current_begin,
                          int current_end) {
  int first_candidate = previous_begin;
  for (int r = current_begin; r < current_end; ++r) {
    const int start = s.run_start[r];
    const int end = s.run_end[r];
    while (first_candidate < current_begin && s.run_end[first_candidate] < start - 1) {
      ++first_candidate;
    }
    for (int p = first_candidate; p < current_begin && s.run_start[p] <= end + 1; ++p) {
      unite(s.parent, r, p);
    }
  }
}

void resetComponents(SegmentScratch& s, std::size_t count) {
  for (auto* sums : {&s.sum_w, &s.sum_wx, &s.sum_wy, &s.sum_wxx, &s.sum_wxy, &s.sum_wyy}) {
    sums->assign(count, 0.0);
  }
  for (auto* counts : {&s.area, &s.peak, &s.saturated}) counts->assign(count, 0);
  s.min_x.assign(count, std::numeric_limits<int>::max());
  s.max_x.assign(count, std::numeric_limits<int>::min());
  // Runs are visited in row order: a component's first run sets its top row, and each later
  // run overwrites its bottom row.
  s.min_y.assign(count, 0);
  s.max_y.assign(count, 0);
}

/// Adds one run's pixels to its component. Sums within a run are exact integers; coordinates
/// are relative to the component's first pixel so the double sums keep their precision on
/// large images.
void accumulateRun(const ImageView& image, int threshold, SegmentScratch& s, int run,
                   int component) {
  const int y = s.run_row[run];
  const int start = s.run_start[run];
  const int end = s.run_end[run];
  const int origin_run = s.first_run[component];
  const int origin_x = s.run_start[origin_run];
  const int origin_y = s.run_row[origin_run];
  const std::uint8_t* row = image.row(y);

  std::int64_t w_sum = 0, wx_sum = 0, wxx_sum = 0;
  int peak = s.peak[component];
  int saturated = 0;
  for (int x = start; x <= end; ++x) {
    const int value = row[x];
    const std::int64_t w = value - threshold;
    const std::int64_t dx = x - origin_x;
    w_sum += w;
    wx_sum += w * dx;
    wxx_sum += w * dx * dx;
    peak = std::max(peak, value);
    saturated += value == 255 ? 1 : 0;
  }
  const auto dy = static_cast<double>(y - origin_y);
  const auto w = static_cast<double>(w_sum);
  const auto wx = static_cast<double>(wx_sum);
  s.sum_w[component] += w;
  s.sum_wx[component] += wx;
  s.sum_wy[component] += w * dy;
  s.sum_wxx[component] += static_cast<double>(wxx_sum);
  s.sum_wxy[component] += wx * dy;
  s.sum_wyy[component] += w * dy * dy;
  s.area[component] += end - start + 1;
  s.peak[component] = peak;
  s.saturated[component] += saturated;
  s.min_x[component] = std::min(s.min_x[component], start);
  s.max_x[component] = std::max(s.max_x[component], end);
  if (run == origin_run) s.min_y[component] = y;
  s.max_y[component] = y;
}

/// Moments → blob. Each pixel is a unit square, not a point, so its own variance of 1/12 per
/// axis is added: a one-pixel-wide line then has a finite minor axis and every elongation is
/// finite without special cases.
Blob makeBlob(const SegmentScratch& s, int component) {
  constexpr double kPixelVariance = 1.0 / 12.0;
  const double w = s.sum_w[component];
  const double mean_x = s.sum_wx[component] / w;
  const double mean_y = s.sum_wy[component] / w;
  const double cxx = s.sum_wxx[component] / w - mean_x * mean_x + kPixelVariance;
  const double cyy = s.sum_wyy[component] / w - mean_y * mean_y + kPixelVariance;
  const double cxy = s.sum_wxy[component] / w - mean_x * mean_y;
  const double half_trace = 0.5 * (cxx + cyy);
  const double spread = std::sqrt(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy);
  // Rounding can make the small eigenvalue a hair below 1/12 but never below zero in practice;
  // the floor keeps the square root and the elongation finite regardless.
  const double minor_variance = std::max(half_trace - spread, kPixelVariance * 0.5);
  const double major_variance = std::max(half_trace + spread, minor_variance);

  const int origin_run = s.first_run[component];
  Blob blob;
  blob.centroid_px = Vec2(s.run_start[origin_run] + mean_x, s.run_row[origin_run] + mean_y);
  blob.weight = w;
  blob.area_px = s.area[component];
  blob.peak = s.peak[component];
  blob.saturated_px = s.saturated[component];
  blob.min_x = s.min_x[component];
  blob.min_y = s.min_y[component];
  blob.max_x = s.max_x[component];
  blob.max_y = s.max_y[component];
  // A uniform ellipse of full axis length a has variance a²/16 along it.
  blob.major_axis_px = 4.0 * std::sqrt(major_variance);
  blob.minor_axis_px = 4.0 * std::sqrt(minor_variance);
  return blob;
}

bool passesLimits(const Blob& blob, const SegmentOptions& options) {
  return blob.area_px >= options.min_area_px && blob.area_px <= options.max_area_px &&
         blob.elongation() <= options.max_elongation && blob.fill() >= options.min_fill;
}

}  // namespace

bool segmentKernelSupported(SegmentKernel kernel) {
  switch (kernel) {
    case SegmentKernel::kAuto:
    case SegmentKernel::kScalar:
      return true;
#ifdef FT_SEGMENT_X86
    case SegmentKernel::kAvx2:
      return __builtin_cpu_supports("avx2");
    case SegmentKernel::kAvx512:
      return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw");
#endif
    default:
      return false;
  }
}

namespace {
constexpr std::array kSimdKernelsWidestFirst = {SegmentKernel::kAvx512, SegmentKernel::kAvx2};
}  // namespace

SegmentKernel widestSegmentKernel() {
  static const SegmentKernel widest = [] {
    for (const SegmentKernel kernel : kSimdKernelsWidestFirst) {
      if (segmentKernelSupported(kernel)) return kernel;
    }
    return SegmentKernel::kScalar;
  }();
  return widest;
}

SegmentKernelTrials::SegmentKernelTrials() {
  for (const SegmentKernel kernel : kSimdKernelsWidestFirst) {
    if (segmentKernelSupported(kernel)) candidates_[static_cast<std::size_t>(candidate_count_++)] = kernel;
  }
  if (candidate_count_ == 0) candidates_[static_cast<std::size_t>(candidate_count_++)] = SegmentKernel::kScalar;
  settled_ = candidate_count_ == 1;
  chosen_ = candidates_[0];
}

SegmentKernelTrials::SegmentKernelTrials(SegmentKernel first, SegmentKernel second)
    : candidates_{first, second}, candidate_count_(2), chosen_(first) {}

SegmentKernelTrials::SegmentKernelTrials(SegmentKernel only)
    : candidates_{only, only}, candidate_count_(1), settled_(true), chosen_(only) {}

SegmentKernel SegmentKernelTrials::next() const {
  return settled_ ? chosen_ : candidates_[static_cast<std::size_t>(turn_)];
}

void SegmentKernelTrials::record(std::int64_t duration_ns) {
  if (settled_) return;
  const auto turn = static_cast<std::size_t>(turn_);
  samples_ns_[turn][static_cast<std::size_t>(sample_count_[turn]++)] = duration_ns;
  turn_ = (turn_ + 1) % candidate_count_;
  if (sample_count_[static_cast<std::size_t>(candidate_count_ - 1)] < kTrialsPerKernel) return;
  int fastest = 0;
  for (int c = 1; c < candidate_count_; ++c) {
    if (medianNs(c) < medianNs(fastest)) fastest = c;
  }
  chosen_ = candidates_[static_cast<std::size_t>(fastest)];
  settled_ = true;
}

std::int64_t SegmentKernelTrials::medianNs(int index) const {
  const auto c = static_cast<std::size_t>(index);
  const int count = sample_count_[c];
  if (count == 0) return 0;
  std::array<std::int64_t, kTrialsPerKernel> sorted = samples_ns_[c];
  const auto middle = sorted.begin() + count / 2;
  std::nth_element(sorted.begin(), middle, sorted.begin() + count);
  return *middle;
}

const char* segmentKernelName(SegmentKernel kernel) {
  switch (kernel) {
    case SegmentKernel::kScalar:
      return "scalar";
    case SegmentKernel::kAvx2:
      return "avx2";
    case SegmentKernel::kAvx512:
      return "avx512";
    default:
      return "auto";
  }
}

void segment(const ImageView& image, const SegmentOptions& options, SegmentScratch& s,
             std::vector<Blob>& out) {
  segmentWith(SegmentKernel::kAuto, image, options, s, out);
}

void segmentWith(SegmentKernel kernel, const ImageView& image, const SegmentOptions& options,
                 SegmentScratch& s, std::vector<Blob>& out) {
  if (kernel == SegmentKernel::kAuto) {
    SegmentKernelTrials& trials = s.kernel_trials;
    if (trials.settled() || image.empty()) {
      segmentWith(trials.next(), image, options, s, out);
      return;
    }
    const auto start = std::chrono::steady_clock::now();
    segmentWith(trials.next(), image, options, s, out);
    trials.record(std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - start).count());
    return;
  }
  if (!segmentKernelSupported(kernel)) kernel = widestSegmentKernel();
  const RowScanner scan_row = rowScanner(kernel);
  out.clear();
  s.run_start.clear();
  s.run_end.clear();
  s.run_row.clear();
  s.run_label.clear();
  s.parent.clear();
  s.first_run.clear();
  if (image.empty()) return;

  const int threshold = std::clamp(options.threshold, 0, 254);

  int previous_begin = 0;
  for (int y = 0; y < image.height_px; ++y) {
    const int current_begin = static_cast<int>(s.run_start.size());
    if (y + kPrefetchRows < image.height_px) {
      const std::uint8_t* ahead = image.row(y + kPrefetchRows);
      for (int x = 0; x < image.width_px; x += 64) __builtin_prefetch(ahead + x);
    }
    scan_row(image.row(y), image.width_px, y, threshold, s);
    const int current_end = static_cast<int>(s.run_start.size());
    connectToPreviousRow(s, previous_begin, current_begin, current_end);
    previous_begin = current_begin;
  }

  const int run_count = static_cast<int>(s.run_start.size());
  s.run_label.resize(static_cast<std::size_t>(run_count));
  for (int r = 0; r < run_count; ++r) {
    const int root = findRoot(s.parent, r);
    if (root == r) {
      s.run_label[r] = static_cast<int>(s.first_run.size());
      s.first_run.push_back(r);
    } else {
      // The root precedes every other run of its component, so its label is already set.
      s.run_label[r] = s.run_label[root];
    }
  }

  const int component_count = static_cast<int>(s.first_run.size());
  resetComponents(s, static_cast<std::size_t>(component_count));
  for (int r = 0; r < run_count; ++r) accumulateRun(image, threshold, s, r, s.run_label[r]);

  for (int c = 0; c < component_count; ++c) {
    // Cheap area test first: most rejected components are single hot pixels.
    if (s.area[c] < options.min_area_px || s.area[c] > options.max_area_px) continue;
    const Blob blob = makeBlob(s, c);
    if (passesLimits(blob, options)) out.push_back(blob);
  }
}

}  // namespace fingertrack
