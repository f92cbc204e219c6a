// Every row-scan kernel (scalar SWAR, AVX2, AVX-512, whichever the CPU has) against a reference
// written here: a pixel-level union-find labelling followed by the moment arithmetic of the
// implementation before the SIMD kernels (per-run integer sums, added in raster order relative to
// the component's first pixel). Equality is exact, bit for bit, on every Blob field.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <numeric>
#include <random>
#include <vector>

#include "fingertrack/sim/simulator.hpp"
#include "fingertrack/vision/segmentation.hpp"
#include "fingertrack/vision/segmentation_kernels.hpp"

namespace fingertrack {
namespace {

// ---------------------------------------------------------------------------------------------
// Reference.

struct Component {
  int origin_x = 0, origin_y = 0;
  double sum_w = 0, sum_wx = 0, sum_wy = 0, sum_wxx = 0, sum_wxy = 0, sum_wyy = 0;
  int area = 0, peak = 0, saturated = 0;
  int min_x = std::numeric_limits<int>::max(), max_x = std::numeric_limits<int>::min();
  int min_y = 0, max_y = 0;
};

int root(std::vector<int>& parent, int i) {
  while (parent[static_cast<size_t>(i)] != i) i = parent[static_cast<size_t>(i)];
  return i;
}

std::vector<Blob> referenceSegment(const ImageView& image, const SegmentOptions& options) {
  std::vector<Blob> out;
  if (image.empty()) return out;
  const int w = image.width_px, h = image.height_px;
  const int t = std::clamp(options.threshold, 0, 254);
  const auto bright = [&](int x, int y) { return image.at(x, y) > t; };
  const auto index = [w](int x, int y) { return y * w + x; };
  std::vector<int> parent(static_cast<size_t>(w) * static_cast<size_t>(h), -1);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (!bright(x, y)) continue;
      const int me = index(x, y);
      parent[static_cast<size_t>(me)] = me;
      for (const auto& [dx, dy] : {std::pair{-1, 0}, {-1, -1}, {0, -1}, {1, -1}}) {
        const int nx = x + dx, ny = y + dy;
        if (nx < 0 || ny < 0 || nx >= w || !bright(nx, ny)) continue;
        const int a = root(parent, me), b = root(parent, index(nx, ny));
        parent[static_cast<size_t>(std::max(a, b))] = std::min(a, b);
      }
    }
  }
  // Components numbered in raster order of their first pixel; their roots are that pixel.
  std::vector<int> number(parent.size(), -1);
  std::vector<Component> components;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w;) {
      if (!bright(x, y)) {
        ++x;
        continue;
      }
      const int r = root(parent, index(x, y));
      if (number[static_cast<size_t>(r)] < 0) {
        number[static_cast<size_t>(r)] = static_cast<int>(components.size());
        components.emplace_back();
        components.back().origin_x = x;
        components.back().origin_y = y;
        components.back().min_y = y;
      }
      Component& c = components[static_cast<size_t>(number[static_cast<size_t>(r)])];
      const int start = x;
      std::int64_t sw = 0, swx = 0, swxx = 0;
      for (; x < w && bright(x, y); ++x) {
        const int value = image.at(x, y);
        const std::int64_t wt = value - t, dx = x - c.origin_x;
        sw += wt;
        swx += wt * dx;
        swxx += wt * dx * dx;
        c.peak = std::max(c.peak, value);
        c.saturated += value == 255;
      }
      const auto dy = static_cast<double>(y - c.origin_y);
      c.sum_w += static_cast<double>(sw);
      c.sum_wx += static_cast<double>(swx);
      c.sum_wy += static_cast<double>(sw) * dy;
      c.sum_wxx += static_cast<double>(swxx);
      c.sum_wxy += static_cast<double>(swx) * dy;
      c.sum_wyy += static_cast<double>(sw) * dy * dy;
      c.area += x - start;
      c.min_x = std::min(c.min_x, start);
      c.max_x = std::max(c.max_x, x - 1);
      c.max_y = y;
    }
  }
  for (const Component& c : components) {
    if (c.area < options.min_area_px || c.area > options.max_area_px) continue;
    const double mx = c.sum_wx / c.sum_w, my = c.sum_wy / c.sum_w;
    const double cxx = c.sum_wxx / c.sum_w - mx * mx + 1.0 / 12.0;
    const double cyy = c.sum_wyy / c.sum_w - my * my + 1.0 / 12.0;
    const double cxy = c.sum_wxy / c.sum_w - mx * my;
    const double half_trace = 0.5 * (cxx + cyy);
    const double spread = std::sqrt(0.25 * (cxx - cyy) * (cxx - cyy) + cxy * cxy);
    const double minor = std::max(half_trace - spread, 1.0 / 24.0);
    const double major = std::max(half_trace + spread, minor);
    Blob b;
    b.centroid_px = Vec2(c.origin_x + mx, c.origin_y + my);
    b.weight = c.sum_w;
    b.area_px = c.area;
    b.peak = c.peak;
    b.saturated_px = c.saturated;
    b.min_x = c.min_x;
    b.min_y = c.min_y;
    b.max_x = c.max_x;
    b.max_y = c.max_y;
    b.major_axis_px = 4.0 * std::sqrt(major);
    b.minor_axis_px = 4.0 * std::sqrt(minor);
    if (b.elongation() <= options.max_elongation && b.fill() >= options.min_fill) out.push_back(b);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------

std::vector<SegmentKernel> supportedKernels() {
  std::vector<SegmentKernel> kernels;
  for (const SegmentKernel k :
       {SegmentKernel::kScalar, SegmentKernel::kAvx2, SegmentKernel::kAvx512, SegmentKernel::kAuto}) {
    if (segmentKernelSupported(k)) kernels.push_back(k);
  }
  return kernels;
}

/// Bit-for-bit: doubles compared with ==, which for finite values is identity of the bits
/// apart from ±0 (a centroid of −0 cannot occur: coordinates are ≥ 0).
void expectIdentical(const std::vector<Blob>& actual, const std::vector<Blob>& expected) {
  ASSERT_EQ(actual.size(), expected.size());
  for (size_t i = 0; i < actual.size(); ++i) {
    const Blob& a = actual[i];
    const Blob& e = expected[i];
    EXPECT_EQ(a.centroid_px.x(), e.centroid_px.x()) << "blob " << i;
    EXPECT_EQ(a.centroid_px.y(), e.centroid_px.y()) << "blob " << i;
    EXPECT_EQ(a.weight, e.weight) << "blob " << i;
    EXPECT_EQ(a.area_px, e.area_px) << "blob " << i;
    EXPECT_EQ(a.peak, e.peak) << "blob " << i;
    EXPECT_EQ(a.saturated_px, e.saturated_px) << "blob " << i;
    EXPECT_EQ(a.min_x, e.min_x) << "blob " << i;
    EXPECT_EQ(a.min_y, e.min_y) << "blob " << i;
    EXPECT_EQ(a.max_x, e.max_x) << "blob " << i;
    EXPECT_EQ(a.max_y, e.max_y) << "blob " << i;
    EXPECT_EQ(a.major_axis_px, e.major_axis_px) << "blob " << i;
    EXPECT_EQ(a.minor_axis_px, e.minor_axis_px) << "blob " << i;
  }
}

/// Every kernel against the reference, one scratch per kernel reused across calls (as on the
/// tracking path). Returns the number of reference blobs, so callers can check the case was
/// not trivially empty.
size_t expectAllKernelsMatch(const ImageView& image, const SegmentOptions& options) {
  const std::vector<Blob> expected = referenceSegment(image, options);
  static std::vector<SegmentScratch> scratches(8);
  std::vector<Blob> blobs;
  const std::vector<SegmentKernel> kernels = supportedKernels();
  for (size_t k = 0; k < kernels.size(); ++k) {
    SCOPED_TRACE(segmentKernelName(kernels[k]));
    segmentWith(kernels[k], image, options, scratches[k], blobs);
    expectIdentical(blobs, expected);
  }
  return expected.size();
}

SegmentOptions acceptEverything(int threshold) {
  SegmentOptions options;
  options.threshold = threshold;
  options.min_area_px = 1;
  options.max_area_px = 1 << 30;
  options.max_elongation = 1e12;
  options.min_fill = 1e-12;
  return options;
}

TEST(SegmentationKernels, ThisMachineHasTheSimdKernels) {
  // Printed, not asserted: a CI machine without AVX2 still runs every test on the kernels it has.
  for (const SegmentKernel k : supportedKernels()) std::printf("kernel %s supported\n", segmentKernelName(k));
  const SegmentKernelTrials trials;
  for (int k = 0; k < trials.candidateCount(); ++k) {
    std::printf("segment() times %s\n", segmentKernelName(trials.candidate(k)));
    EXPECT_TRUE(segmentKernelSupported(trials.candidate(k)));
    EXPECT_NE(trials.candidate(k), SegmentKernel::kAuto);
  }
  EXPECT_TRUE(segmentKernelSupported(SegmentKernel::kScalar));
  EXPECT_TRUE(segmentKernelSupported(widestSegmentKernel()));
  EXPECT_NE(widestSegmentKernel(), SegmentKernel::kAuto);
}

TEST(SegmentKernelTrials, TakesTurnsThenKeepsTheKernelWithTheLowerMedian) {
  SegmentKernelTrials trials(SegmentKernel::kAvx512, SegmentKernel::kAvx2);
  // The first kernel is faster on most frames but has the single fastest and slowest frames
  // too: a mean or a minimum would mislead, the median does not.
  const std::int64_t avx512_ns[] = {130000, 50000, 132000, 129000, 131000, 2000000, 133000, 128000, 134000};
  const std::int64_t avx2_ns[] = {111000, 112000, 110000, 113000, 109000, 111000, 112000, 110000, 114000};
  for (int i = 0; i < SegmentKernelTrials::kTrialsPerKernel; ++i) {
    ASSERT_FALSE(trials.settled());
    EXPECT_EQ(trials.next(), SegmentKernel::kAvx512) << "turn " << i;
    trials.record(avx512_ns[i]);
    ASSERT_FALSE(trials.settled());
    EXPECT_EQ(trials.next(), SegmentKernel::kAvx2) << "turn " << i;
    trials.record(avx2_ns[i]);
  }
  ASSERT_TRUE(trials.settled());
  EXPECT_EQ(trials.medianNs(0), 131000);
  EXPECT_EQ(trials.medianNs(1), 111000);
  EXPECT_EQ(trials.next(), SegmentKernel::kAvx2);
  trials.record(1);  // settled: later frames change nothing
  EXPECT_EQ(trials.next(), SegmentKernel::kAvx2);
  EXPECT_EQ(trials.medianNs(1), 111000);

  SegmentKernelTrials reversed(SegmentKernel::kAvx2, SegmentKernel::kAvx512);
  for (int i = 0; i < SegmentKernelTrials::kTrialsPerKernel; ++i) {
    reversed.record(avx2_ns[i]);
    reversed.record(avx2_ns[i] - 20000);
  }
  EXPECT_EQ(reversed.next(), SegmentKernel::kAvx512);
}

TEST(SegmentKernelTrials, ASingleCandidateIsSettledFromTheStart) {
  const SegmentKernelTrials only(SegmentKernel::kScalar);
  EXPECT_TRUE(only.settled());
  EXPECT_EQ(only.next(), SegmentKernel::kScalar);
}

TEST(SegmentKernelTrials, SegmentSettlesOnItsOwnFramesWithTheSameBlobs) {
  // Real frames through segment(): every frame of the trials, whichever kernel its turn gave,
  // has the reference's blobs, and after the trials the scratch keeps one supported kernel.
  sim::ScenarioSpec spec = sim::scenarioByName("clutter20");
  spec.frames = 1;
  sim::Simulator simulator(sim::makeRig(), GloveModel{}, spec);
  std::vector<Image> images;
  sim::FrameTruth truth;
  simulator.render(0, images, truth);
  const Image& image = images[0];
  const SegmentOptions options;
  const std::vector<Blob> expected = referenceSegment(image.view(), options);
  ASSERT_GE(expected.size(), 4u);
  SegmentScratch scratch;
  std::vector<Blob> blobs;
  const int trial_frames = scratch.kernel_trials.candidateCount() == 1
                               ? 0
                               : 2 * SegmentKernelTrials::kTrialsPerKernel;
  for (int frame = 0; frame < trial_frames + 3; ++frame) {
    SCOPED_TRACE(frame);
    EXPECT_EQ(scratch.kernel_trials.settled(), frame >= trial_frames);
    segment(image.view(), options, scratch, blobs);
    expectIdentical(blobs, expected);
  }
  EXPECT_TRUE(scratch.kernel_trials.settled());
  EXPECT_TRUE(segmentKernelSupported(scratch.kernel_trials.next()));
  if (trial_frames > 0) {
    for (int k = 0; k < scratch.kernel_trials.candidateCount(); ++k) {
      EXPECT_GT(scratch.kernel_trials.medianNs(k), 0) << k;
    }
  }
}

TEST(SegmentationKernels, EveryThresholdAndRowAlignmentGivesTheSameRuns) {
  // 300 shuffled values (all 256 levels and more), at every start offset within a 64-byte line,
  // so that each pixel meets every position within a vector and the tails take every length.
  std::vector<std::uint8_t> values(300);
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> level(0, 255);
  std::iota(values.begin(), values.begin() + 256, 0);
  for (size_t i = 256; i < values.size(); ++i) values[i] = static_cast<std::uint8_t>(level(rng));
  std::shuffle(values.begin(), values.end(), rng);
  std::vector<std::uint8_t> buffer(64 + values.size() + 64, 0);
  for (int offset = 0; offset < 64; offset += 1) {
    std::fill(buffer.begin(), buffer.end(), 0);
    std::copy(values.begin(), values.end(), buffer.begin() + offset);
    for (const int width : {300, 257, 255, 129, 128, 127, 65, 64, 63, 1}) {
      const ImageView view{buffer.data() + offset, width, 1, width};
      for (int t = 0; t <= 254; t += offset % 2 == 0 ? 1 : 7) {
        SCOPED_TRACE(testing::Message() << "offset " << offset << " width " << width << " t " << t);
        expectAllKernelsMatch(view, acceptEverything(t));
        if (HasFailure()) return;
      }
    }
  }
}

TEST(SegmentationKernels, RunsCrossingEveryVectorBoundary) {
  // One bright run [a, b] in a dark row of 400 pixels, for starts and ends around each multiple
  // of 32 and 64 (where masks and 128-pixel steps meet); two rows so that runs also connect.
  Image image(400, 2, 10);
  std::vector<int> edges;
  for (int m = 0; m <= 400; m += 32) {
    for (int d = -2; d <= 2; ++d) {
      if (m + d >= 0 && m + d < 400) edges.push_back(m + d);
    }
  }
  for (const int a : edges) {
    for (const int b : edges) {
      if (b < a) continue;
      std::fill(image.pixels.begin(), image.pixels.end(), 10);
      for (int x = a; x <= b; ++x) image.row(0)[x] = static_cast<std::uint8_t>(200 + x % 50);
      image.row(1)[std::min(399, b + 1)] = 255;  // diagonal neighbour of the run's end
      SCOPED_TRACE(testing::Message() << "run " << a << ".." << b);
      ASSERT_GE(expectAllKernelsMatch(image.view(), acceptEverything(100)), 1u);
    }
  }
}

TEST(SegmentationKernels, RandomImagesStridedAndUnaligned) {
  std::mt19937 rng(11);
  size_t blobs = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const int width = 1 + static_cast<int>(rng() % 400);
    const int height = 1 + static_cast<int>(rng() % 40);
    const int offset = static_cast<int>(rng() % 64);
    const int stride = width + offset + static_cast<int>(rng() % 70);
    const int threshold = static_cast<int>(rng() % 255);
    // Sparse speckle, clustered spots and dense noise: the densities the kernels branch on.
    const double density = std::array{0.002, 0.02, 0.2, 0.6}[static_cast<size_t>(trial % 4)];
    std::bernoulli_distribution lit(density);
    std::uniform_int_distribution<int> value(0, 255);
    std::vector<std::uint8_t> buffer(static_cast<size_t>(stride) * static_cast<size_t>(height) + 64);
    for (auto& pixel : buffer) {
      const int v = value(rng);
      pixel = static_cast<std::uint8_t>(lit(rng) ? std::max(v, threshold + 1) : std::min(v, threshold));
    }
    const ImageView view{buffer.data() + offset, width, height, stride};
    SCOPED_TRACE(testing::Message() << "trial " << trial << " " << width << "x" << height
                                    << " stride " << stride << " offset " << offset << " t "
                                    << threshold);
    blobs += expectAllKernelsMatch(view, acceptEverything(threshold));
    SegmentOptions limits;  // the default area and shape limits, at the trial's threshold
    limits.threshold = threshold;
    expectAllKernelsMatch(view, limits);
    if (HasFailure()) return;
  }
  EXPECT_GT(blobs, 1000u);
}

TEST(SegmentationKernels, SimulatedFramesWithClutter) {
  // The simulator's realistic frames: noisy dim scene, saturated markers with halos, glints.
  sim::ScenarioSpec spec = sim::scenarioByName("clutter20");
  spec.glints_per_image = 50;
  spec.frames = 6;
  sim::Simulator simulator(sim::makeRig(), GloveModel{}, spec);
  std::vector<Image> images;
  sim::FrameTruth truth;
  for (int i = 0; i < spec.frames; ++i) {
    simulator.render(i, images, truth);
    for (const Image& image : images) {
      SCOPED_TRACE(testing::Message() << "frame " << i);
      EXPECT_GE(expectAllKernelsMatch(image.view(), SegmentOptions{}), 4u);
      for (const int t : {20, 100, 254}) expectAllKernelsMatch(image.view(), acceptEverything(t));
    }
  }
}

TEST(SegmentationKernels, UnsupportedKernelFallsBackToTheWidest) {
  Image image(200, 3, 0);
  image.row(1)[150] = 250;
  SegmentScratch scratch;
  std::vector<Blob> blobs;
  for (const SegmentKernel k : {SegmentKernel::kAvx512, SegmentKernel::kAvx2, SegmentKernel::kAuto}) {
    segmentWith(k, image.view(), acceptEverything(100), scratch, blobs);
    ASSERT_EQ(blobs.size(), 1u) << segmentKernelName(k);
    EXPECT_EQ(blobs[0].min_x, 150);
  }
}

}  // namespace
}  // namespace fingertrack
