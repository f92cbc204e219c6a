#include "fingertrack/vision/segmentation.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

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

/// Answers "does any byte of a word exceed the threshold" with exact per-byte results, so the
/// first bright byte can be located from the mask. Adding (127 − t mod 128) to the low seven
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

/// Byte offset of the lowest-addressed flagged byte of a non-zero mask.
int firstFlaggedByte(std::uint64_t mask) {
  if constexpr (std::endian::native == std::endian::little) {
    return std::countr_zero(mask) / 8;
  } else {
    return std::countl_zero(mask) / 8;
  }
}

/// Finds the runs of pixels brighter than `threshold` in one row and appends them.
void findRuns(const std::uint8_t* row, int width, int y, int threshold, const BrightByteMask& mask,
              SegmentScratch& s) {
  const auto bright = [&](int x) { return row[x] > threshold; };
  int x = 0;
  while (x < width) {
    // Skip dark pixels a word at a time; bright pixels are rare in IR tracking images.
    while (x + 8 <= width) {
      std::uint64_t word;
      std::memcpy(&word, row + x, sizeof word);
      const std::uint64_t flagged = mask(word);
      if (flagged != 0) {
        x += firstFlaggedByte(flagged);
        break;
      }
      x += 8;
    }
    while (x < width && !bright(x)) ++x;
    if (x >= width) break;
    const int start = x;
    while (x < width && bright(x)) ++x;
    s.run_start.push_back(start);
    s.run_end.push_back(x - 1);
    s.run_row.push_back(y);
    const int index = static_cast<int>(s.parent.size());
    s.parent.push_back(index);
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

void segment(const ImageView& image, const SegmentOptions& options, SegmentScratch& s,
             std::vector<Blob>& out) {
  out.clear();
  s.run_start.clear();
  s.run_end.clear();
  s.run_row.clear();
  s.run_label.clear();
  s.parent.clear();
  s.first_run.clear();
  if (image.empty()) return;

  const int threshold = std::clamp(options.threshold, 0, 254);
  const BrightByteMask mask(threshold);

  int previous_begin = 0;
  for (int y = 0; y < image.height_px; ++y) {
    const int current_begin = static_cast<int>(s.run_start.size());
    findRuns(image.row(y), image.width_px, y, threshold, mask, s);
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
