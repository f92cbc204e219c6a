// Segmentation against ground truth made here: analytic spots integrated over each pixel, drawn
// shapes, and a brute-force flood fill as an independent reference labelling.
#include "fingertrack/vision/segmentation.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>
#include <vector>

namespace fingertrack {
namespace {

// ---------------------------------------------------------------------------------------------
// Ground truth: radially symmetric spots, integrated over each pixel by supersampling.

enum class Profile { kSoftDisc, kGaussian };

struct Spot {
  double cx = 0, cy = 0;
  /// Soft disc: the disc's diameter. Gaussian: 4σ.
  double diameter = 8;
  /// Soft disc only: σ of the optics' Gaussian blur applied to the disc edge.
  double blur_sigma = 0.7;
  double peak = 190;
  Profile profile = Profile::kSoftDisc;
};

/// Unit-peak intensity at distance r from the centre. The soft disc is the disc's edge blurred by
/// a Gaussian across it, which is a close approximation of disc ⊗ Gaussian while the radius is
/// large against σ.
double spotProfile(const Spot& spot, double r) {
  if (spot.profile == Profile::kGaussian) {
    const double sigma = spot.diameter / 4.0;
    return std::exp(-0.5 * r * r / (sigma * sigma));
  }
  const double radius = spot.diameter / 2.0;
  return 0.5 * std::erfc((r - radius) / (std::sqrt(2.0) * spot.blur_sigma));
}

/// Mean of the profile over pixel (x, y), i.e. over [x−½, x+½] × [y−½, y+½].
double pixelIntegral(const Spot& spot, int x, int y) {
  constexpr int kSub = 12;
  double sum = 0;
  for (int j = 0; j < kSub; ++j) {
    for (int i = 0; i < kSub; ++i) {
      const double px = x - 0.5 + (i + 0.5) / kSub;
      const double py = y - 0.5 + (j + 0.5) / kSub;
      sum += spotProfile(spot, std::hypot(px - spot.cx, py - spot.cy));
    }
  }
  return sum / (kSub * kSub);
}

struct RenderOptions {
  double background = 10;
  double noise_sigma = 0;
  unsigned seed = 1;
};

Image render(int width, int height, const std::vector<Spot>& spots, const RenderOptions& opt) {
  std::vector<double> radiance(static_cast<size_t>(width) * static_cast<size_t>(height),
                               opt.background);
  for (const Spot& spot : spots) {
    const int reach = static_cast<int>(std::ceil(spot.diameter + 6 * spot.blur_sigma + 2));
    const int x0 = std::max(0, static_cast<int>(spot.cx) - reach);
    const int x1 = std::min(width - 1, static_cast<int>(spot.cx) + reach);
    const int y0 = std::max(0, static_cast<int>(spot.cy) - reach);
    const int y1 = std::min(height - 1, static_cast<int>(spot.cy) + reach);
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        radiance[static_cast<size_t>(y * width + x)] += spot.peak * pixelIntegral(spot, x, y);
      }
    }
  }
  std::mt19937 rng(opt.seed);
  std::normal_distribution<double> noise(0.0, opt.noise_sigma > 0 ? opt.noise_sigma : 1.0);
  Image image(width, height);
  for (size_t i = 0; i < radiance.size(); ++i) {
    const double value = radiance[i] + (opt.noise_sigma > 0 ? noise(rng) : 0.0);
    image.pixels[i] = static_cast<std::uint8_t>(std::clamp(std::lround(value), 0L, 255L));
  }
  return image;
}

/// A grid of spots of one diameter at random sub-pixel positions, far enough apart not to touch.
std::vector<Spot> spotGrid(double diameter, Profile profile, int columns, int rows, int pitch,
                           unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> offset(0.0, 1.0);
  std::vector<Spot> spots;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < columns; ++c) {
      Spot spot;
      spot.cx = pitch * (c + 1) + offset(rng);
      spot.cy = pitch * (r + 1) + offset(rng);
      spot.diameter = diameter;
      spot.profile = profile;
      spots.push_back(spot);
    }
  }
  return spots;
}

struct CentroidErrors {
  double rms_px = 0;
  int matched = 0;
  int blobs = 0;
};

CentroidErrors centroidErrors(const std::vector<Spot>& spots, const std::vector<Blob>& blobs) {
  CentroidErrors errors;
  errors.blobs = static_cast<int>(blobs.size());
  double sum_sq = 0;
  for (const Spot& spot : spots) {
    double best = 1e9;
    for (const Blob& blob : blobs) {
      best = std::min(best, (blob.centroid_px - Vec2(spot.cx, spot.cy)).norm());
    }
    if (best < 2.0) {
      ++errors.matched;
      sum_sq += best * best;
    }
  }
  errors.rms_px = errors.matched > 0 ? std::sqrt(sum_sq / errors.matched) : 1e9;
  return errors;
}

SegmentOptions spotOptions() {
  SegmentOptions options;
  options.threshold = 50;
  return options;
}

// ---------------------------------------------------------------------------------------------
// Reference labelling: flood fill with an explicit stack, statistics computed directly.

struct ReferenceBlob {
  Vec2 centroid{0, 0};
  double weight = 0;
  int area = 0, peak = 0, saturated = 0;
  int min_x = 0, min_y = 0, max_x = 0, max_y = 0;
  double major = 0, minor = 0;
};

std::vector<ReferenceBlob> floodFillReference(const ImageView& image, int threshold) {
  const int w = image.width_px, h = image.height_px;
  std::vector<char> visited(static_cast<size_t>(w) * static_cast<size_t>(h), 0);
  std::vector<ReferenceBlob> blobs;
  const auto bright = [&](int x, int y) { return image.at(x, y) > threshold; };
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (!bright(x, y) || visited[static_cast<size_t>(y * w + x)]) continue;
      std::vector<std::pair<int, int>> pixels, stack{{x, y}};
      visited[static_cast<size_t>(y * w + x)] = 1;
      while (!stack.empty()) {
        const auto [px, py] = stack.back();
        stack.pop_back();
        pixels.emplace_back(px, py);
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            const int nx = px + dx, ny = py + dy;
            if (nx < 0 || ny < 0 || nx >= w || ny >= h) continue;
            if (!bright(nx, ny) || visited[static_cast<size_t>(ny * w + nx)]) continue;
            visited[static_cast<size_t>(ny * w + nx)] = 1;
            stack.emplace_back(nx, ny);
          }
        }
      }
      ReferenceBlob blob;
      blob.min_x = blob.max_x = x;
      blob.min_y = blob.max_y = y;
      Vec2 sum(0, 0);
      for (const auto& [px, py] : pixels) {
        const int value = image.at(px, py);
        const double wt = value - threshold;
        blob.weight += wt;
        sum += wt * Vec2(px, py);
        ++blob.area;
        blob.peak = std::max(blob.peak, value);
        blob.saturated += value == 255;
        blob.min_x = std::min(blob.min_x, px);
        blob.max_x = std::max(blob.max_x, px);
        blob.min_y = std::min(blob.min_y, py);
        blob.max_y = std::max(blob.max_y, py);
      }
      blob.centroid = sum / blob.weight;
      Mat2 cov = Mat2::Identity() / 12.0;  // each pixel a unit square
      for (const auto& [px, py] : pixels) {
        const Vec2 d = Vec2(px, py) - blob.centroid;
        cov += (image.at(px, py) - threshold) / blob.weight * d * d.transpose();
      }
      const Eigen::SelfAdjointEigenSolver<Mat2> eig(cov);
      blob.minor = 4 * std::sqrt(eig.eigenvalues()(0));
      blob.major = 4 * std::sqrt(eig.eigenvalues()(1));
      blobs.push_back(blob);
    }
  }
  return blobs;
}

/// Limits that let every component through, to compare labelling alone.
SegmentOptions acceptEverything(int threshold) {
  SegmentOptions options;
  options.threshold = threshold;
  options.min_area_px = 1;
  options.max_area_px = 1 << 30;
  options.max_elongation = 1e12;
  options.min_fill = 1e-12;
  return options;
}

void expectMatchesReference(const ImageView& image, int threshold) {
  SegmentScratch scratch;
  std::vector<Blob> blobs;
  segment(image, acceptEverything(threshold), scratch, blobs);
  const std::vector<ReferenceBlob> reference = floodFillReference(image, threshold);
  ASSERT_EQ(blobs.size(), reference.size());
  for (size_t i = 0; i < blobs.size(); ++i) {
    const Blob& b = blobs[i];
    const ReferenceBlob& r = reference[i];
    EXPECT_EQ(b.area_px, r.area) << "blob " << i;
    EXPECT_EQ(b.peak, r.peak);
    EXPECT_EQ(b.saturated_px, r.saturated);
    EXPECT_EQ(b.min_x, r.min_x);
    EXPECT_EQ(b.max_x, r.max_x);
    EXPECT_EQ(b.min_y, r.min_y);
    EXPECT_EQ(b.max_y, r.max_y);
    EXPECT_DOUBLE_EQ(b.weight, r.weight);
    EXPECT_NEAR(b.centroid_px.x(), r.centroid.x(), 1e-9);
    EXPECT_NEAR(b.centroid_px.y(), r.centroid.y(), 1e-9);
    EXPECT_NEAR(b.major_axis_px, r.major, 1e-6);
    EXPECT_NEAR(b.minor_axis_px, r.minor, 1e-6);
  }
}

Image fromMask(const std::vector<std::string>& rows, std::uint8_t on = 200) {
  Image image(static_cast<int>(rows.front().size()), static_cast<int>(rows.size()));
  for (int y = 0; y < image.height_px; ++y) {
    for (int x = 0; x < image.width_px; ++x) {
      image.row(y)[x] = rows[static_cast<size_t>(y)][static_cast<size_t>(x)] == '#' ? on : 0;
    }
  }
  return image;
}

std::vector<Blob> segmentAll(const Image& image, const SegmentOptions& options) {
  SegmentScratch scratch;
  std::vector<Blob> blobs;
  segment(image.view(), options, scratch, blobs);
  return blobs;
}

// ---------------------------------------------------------------------------------------------
// Centroid accuracy.

TEST(SegmentationAccuracy, NoiseFreeCentroidsWithinThreeHundredthsOfAPixel) {
  for (const Profile profile : {Profile::kSoftDisc, Profile::kGaussian}) {
    for (const double diameter : {4.0, 6.0, 8.0, 10.0, 12.0}) {
      const std::vector<Spot> spots =
          spotGrid(diameter, profile, 8, 6, 32, static_cast<unsigned>(diameter * 10));
      const Image image = render(9 * 32, 7 * 32, spots, {});
      const std::vector<Blob> blobs = segmentAll(image, spotOptions());
      const CentroidErrors errors = centroidErrors(spots, blobs);
      EXPECT_EQ(errors.blobs, static_cast<int>(spots.size())) << "diameter " << diameter;
      EXPECT_EQ(errors.matched, static_cast<int>(spots.size())) << "diameter " << diameter;
      // A Gaussian of σ = 1 px has only about nine pixels above a threshold at a quarter of its
      // peak; the truncation of (I − t) then biases the centroid by up to ~0.03 px depending on
      // the sub-pixel phase, so that one case gets a looser bound (measured 0.03 px RMS).
      const bool few_pixels = profile == Profile::kGaussian && diameter < 5;
      EXPECT_LE(errors.rms_px, few_pixels ? 0.05 : 0.03)
          << "diameter " << diameter << " profile " << static_cast<int>(profile);
      std::printf("noise-free %s d=%4.1f px: centroid RMS %.4f px\n",
                  profile == Profile::kGaussian ? "gaussian " : "soft disc", diameter,
                  errors.rms_px);
      for (const Blob& blob : blobs) EXPECT_EQ(blob.saturated_px, 0);
    }
  }
}

TEST(SegmentationAccuracy, NoisyCentroidsWithinATenthOfAPixel) {
  RenderOptions noisy;
  noisy.background = 10;
  noisy.noise_sigma = 2.0;
  for (const double diameter : {4.0, 6.0, 8.0, 10.0, 12.0}) {
    noisy.seed = static_cast<unsigned>(diameter);
    const std::vector<Spot> spots =
        spotGrid(diameter, Profile::kSoftDisc, 8, 6, 32, static_cast<unsigned>(diameter * 7));
    const Image image = render(9 * 32, 7 * 32, spots, noisy);
    const std::vector<Blob> blobs = segmentAll(image, spotOptions());
    const CentroidErrors errors = centroidErrors(spots, blobs);
    EXPECT_EQ(errors.blobs, static_cast<int>(spots.size())) << "diameter " << diameter;
    EXPECT_EQ(errors.matched, static_cast<int>(spots.size())) << "diameter " << diameter;
    EXPECT_LE(errors.rms_px, 0.1) << "diameter " << diameter;
    std::printf("noisy soft disc d=%4.1f px: centroid RMS %.4f px\n", diameter, errors.rms_px);
  }
}

TEST(SegmentationAccuracy, AxesOfAUniformDiscAreItsDiameter) {
  Spot spot;
  spot.cx = 20.3;
  spot.cy = 19.8;
  spot.diameter = 16;
  spot.blur_sigma = 0.05;  // nearly a hard edge: every blob pixel near full brightness
  spot.peak = 240;
  RenderOptions flat;
  flat.background = 0;
  SegmentOptions options;
  options.threshold = 120;  // the half-brightness edge of the disc
  const std::vector<Blob> blobs = segmentAll(render(40, 40, {spot}, flat), options);
  ASSERT_EQ(blobs.size(), 1u);
  // Weights (I − t) are not uniform at the anti-aliased edge, so allow a pixel's worth.
  EXPECT_NEAR(blobs[0].major_axis_px, 16.0, 1.0);
  EXPECT_NEAR(blobs[0].minor_axis_px, 16.0, 1.0);
  EXPECT_LT(blobs[0].elongation(), 1.05);
  EXPECT_NEAR(blobs[0].fill(), kPi / 4, 0.05);
}

// ---------------------------------------------------------------------------------------------
// Connectivity.

TEST(SegmentationConnectivity, DiagonalNeighboursJoin) {
  const SegmentOptions options = acceptEverything(100);
  const std::vector<Blob> main_diagonal = segmentAll(fromMask({"#..", ".#.", "..#"}), options);
  ASSERT_EQ(main_diagonal.size(), 1u);
  EXPECT_EQ(main_diagonal[0].area_px, 3);
  const std::vector<Blob> anti_diagonal = segmentAll(fromMask({"..#", ".#.", "#.."}), options);
  ASSERT_EQ(anti_diagonal.size(), 1u);
  EXPECT_EQ(anti_diagonal[0].area_px, 3);
  EXPECT_NEAR(anti_diagonal[0].centroid_px.x(), 1.0, 1e-12);
  EXPECT_NEAR(anti_diagonal[0].centroid_px.y(), 1.0, 1e-12);
}

TEST(SegmentationConnectivity, AOnePixelGapSeparates) {
  const SegmentOptions options = acceptEverything(100);
  EXPECT_EQ(segmentAll(fromMask({"#.#"}), options).size(), 2u);
  EXPECT_EQ(segmentAll(fromMask({"#", ".", "#"}), options).size(), 2u);
  EXPECT_EQ(segmentAll(fromMask({"#..", "..#"}), options).size(), 2u);
}

TEST(SegmentationConnectivity, UShapesAndCombsMergeThroughLaterRows) {
  const SegmentOptions options = acceptEverything(100);
  // Arms first seen as separate runs must end up one blob once a lower row joins them.
  const Image u = fromMask({
      "#....#",
      "#....#",
      "#....#",
      "######",
  });
  const std::vector<Blob> u_blobs = segmentAll(u, options);
  ASSERT_EQ(u_blobs.size(), 1u);
  EXPECT_EQ(u_blobs[0].area_px, 12);
  const Image comb = fromMask({
      "#.#.#.#.#",
      "#.#.#.#.#",
      "#########",
      "#.......#",
      "#.......#",
  });
  ASSERT_EQ(segmentAll(comb, options).size(), 1u);
  expectMatchesReference(comb.view(), 100);
  // An upside-down W joined by a diagonal at the bottom.
  const Image joined_diagonally = fromMask({
      "#...#...#",
      "#...#...#",
      ".#.#.#.#.",
      "..#...#..",
  });
  ASSERT_EQ(segmentAll(joined_diagonally, options).size(), 1u);
}

/// Square spiral walked inwards from the top-left corner, one pixel wide, arms two pixels
/// apart so that no two arms touch even diagonally.
Image spiral(int size) {
  Image image(size, size);
  const int step_x[] = {1, 0, -1, 0};
  const int step_y[] = {0, 1, 0, -1};
  int x = 0, y = 0, direction = 0;
  image.row(0)[0] = 230;
  // Segment lengths s−1, s−1, s−1, s−3, s−3, s−5, s−5, …
  for (int segment = 0, length = size - 1; length > 0; ++segment) {
    for (int i = 0; i < length; ++i) {
      x += step_x[direction];
      y += step_y[direction];
      image.row(y)[x] = 230;
    }
    direction = (direction + 1) % 4;
    if (segment >= 2 && segment % 2 == 0) length -= 2;
  }
  return image;
}

TEST(SegmentationConnectivity, SpiralIsOneBlob) {
  const Image image = spiral(41);
  const int lit = static_cast<int>(std::count_if(image.pixels.begin(), image.pixels.end(),
                                                 [](std::uint8_t v) { return v > 100; }));
  const std::vector<ReferenceBlob> reference = floodFillReference(image.view(), 100);
  ASSERT_EQ(reference.size(), 1u) << "the test spiral itself must be connected";
  const std::vector<Blob> blobs = segmentAll(image, acceptEverything(100));
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_EQ(blobs[0].area_px, lit);
  expectMatchesReference(image.view(), 100);
}

TEST(SegmentationConnectivity, RandomImagesMatchFloodFill) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 40; ++trial) {
    const int width = 1 + static_cast<int>(rng() % 70);
    const int height = 1 + static_cast<int>(rng() % 50);
    const double density = 0.05 + 0.1 * (trial % 8);
    std::bernoulli_distribution lit(density);
    std::uniform_int_distribution<int> value(0, 255);
    Image image(width, height);
    const int threshold = static_cast<int>(rng() % 255);
    for (auto& pixel : image.pixels) {
      const int v = value(rng);
      pixel = static_cast<std::uint8_t>(lit(rng) ? std::max(v, threshold + 1)
                                                 : std::min(v, threshold));
    }
    SCOPED_TRACE(testing::Message() << "trial " << trial << " " << width << "x" << height
                                    << " threshold " << threshold);
    expectMatchesReference(image.view(), threshold);
  }
}

// ---------------------------------------------------------------------------------------------
// Word-at-a-time skipping must agree with the per-pixel rule at every threshold and alignment.

TEST(SegmentationThreshold, EveryThresholdCountsExactlyTheBrighterPixels) {
  std::vector<std::uint8_t> values(256);
  std::iota(values.begin(), values.end(), 0);
  std::shuffle(values.begin(), values.end(), std::mt19937(3));
  // Misalign the row start to exercise unaligned word loads and the scalar tail.
  for (const int offset : {0, 3}) {
    std::vector<std::uint8_t> buffer(static_cast<size_t>(offset) + values.size() + 5, 0);
    std::copy(values.begin(), values.end(), buffer.begin() + offset);
    const ImageView view{buffer.data() + offset, 256, 1, 256};
    SegmentScratch scratch;
    std::vector<Blob> blobs;
    for (int t = 0; t <= 254; ++t) {
      segment(view, acceptEverything(t), scratch, blobs);
      int area = 0;
      for (const Blob& blob : blobs) area += blob.area_px;
      EXPECT_EQ(area, 255 - t) << "threshold " << t;
    }
  }
}

TEST(SegmentationThreshold, PixelsAtTheThresholdAreDark) {
  Image image(10, 1, 100);
  image.row(0)[9] = 101;
  const std::vector<Blob> blobs = segmentAll(image, acceptEverything(100));
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_EQ(blobs[0].area_px, 1);
  EXPECT_EQ(blobs[0].min_x, 9);
  EXPECT_DOUBLE_EQ(blobs[0].weight, 1.0);
}

TEST(SegmentationThreshold, StridedViewOfALargerBuffer) {
  Image big(40, 20, 0);
  // A 3×3 block at (11..13, 5..7) of the big image; the view starts at (9, 4).
  for (int y = 5; y <= 7; ++y) {
    for (int x = 11; x <= 13; ++x) big.row(y)[x] = 150;
  }
  big.row(6)[12] = 250;
  big.row(0)[35] = 255;  // outside the view
  const ImageView view{big.row(4) + 9, 17, 10, big.width_px};
  SegmentScratch scratch;
  std::vector<Blob> blobs;
  segment(view, acceptEverything(100), scratch, blobs);
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_EQ(blobs[0].area_px, 9);
  EXPECT_EQ(blobs[0].peak, 250);
  EXPECT_DOUBLE_EQ(blobs[0].weight, 8 * 50 + 150);
  EXPECT_NEAR(blobs[0].centroid_px.x(), 3.0, 1e-12);
  EXPECT_NEAR(blobs[0].centroid_px.y(), 2.0, 1e-12);
  EXPECT_EQ(blobs[0].min_x, 2);
  EXPECT_EQ(blobs[0].max_y, 3);
}

// ---------------------------------------------------------------------------------------------
// Area and shape limits.

Image canvas(int width, int height) { return Image(width, height, 5); }

void drawDisc(Image& image, double cx, double cy, double radius, std::uint8_t value) {
  for (int y = 0; y < image.height_px; ++y) {
    for (int x = 0; x < image.width_px; ++x) {
      if (std::hypot(x - cx, y - cy) <= radius) image.row(y)[x] = value;
    }
  }
}

TEST(SegmentationLimits, DefaultsKeepABallAndRejectALineAStreakAndARing) {
  Image image = canvas(200, 100);
  drawDisc(image, 20, 20, 4, 250);                                     // ball
  for (int i = 0; i < 25; ++i) image.row(50 + i)[10 + i] = 250;        // diagonal line
  for (int y = 10; y < 13; ++y) {
    for (int x = 60; x < 100; ++x) image.row(y)[x] = 250;              // streak 40×3
  }
  for (int y = 0; y < 100; ++y) {
    for (int x = 100; x < 200; ++x) {
      const double r = std::hypot(x - 150, y - 50);
      if (r >= 14 && r <= 15.5) image.row(y)[x] = 250;                  // thin ring
    }
  }
  const std::vector<Blob> kept = segmentAll(image, SegmentOptions{});
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_NEAR(kept[0].centroid_px.x(), 20.0, 1e-9);
  EXPECT_NEAR(kept[0].centroid_px.y(), 20.0, 1e-9);

  // Each rejection is due to its own limit: relaxing only that one lets the shape through.
  const std::vector<ReferenceBlob> all = floodFillReference(image.view(), 60);
  ASSERT_EQ(all.size(), 4u);
  SegmentOptions long_ok;
  long_ok.max_elongation = 100;
  EXPECT_EQ(segmentAll(image, long_ok).size(), 2u) << "ball + streak (the line fails fill)";
  SegmentOptions sparse_ok;
  sparse_ok.min_fill = 0.01;
  EXPECT_EQ(segmentAll(image, sparse_ok).size(), 2u) << "ball + ring (line, streak too long)";
  SegmentOptions both_ok = long_ok;
  both_ok.min_fill = 0.01;
  EXPECT_EQ(segmentAll(image, both_ok).size(), 4u);
}

TEST(SegmentationLimits, ShapeMeasuresOfAStreakAndARing) {
  Image streak = canvas(60, 10);
  for (int y = 3; y < 6; ++y) {
    for (int x = 10; x < 50; ++x) streak.row(y)[x] = 200;
  }
  const std::vector<Blob> s = segmentAll(streak, acceptEverything(60));
  ASSERT_EQ(s.size(), 1u);
  // A uniform 40×3 rectangle: axes 4·sqrt(L²/12) = L·2/√3.
  EXPECT_NEAR(s[0].major_axis_px, 40 * 2 / std::sqrt(3.0), 1e-9);
  EXPECT_NEAR(s[0].minor_axis_px, 3 * 2 / std::sqrt(3.0), 1e-9);
  EXPECT_NEAR(s[0].elongation(), 40.0 / 3.0, 1e-9);
  EXPECT_DOUBLE_EQ(s[0].fill(), 1.0);
}

TEST(SegmentationLimits, AreaLimitsRejectHotPixelsAndFloods) {
  Image image = canvas(300, 120);
  image.row(5)[5] = 255;                 // hot pixel
  image.row(5)[50] = image.row(5)[51] = 255;  // two hot pixels
  drawDisc(image, 30, 60, 3, 250);       // small ball, 29 px
  drawDisc(image, 200, 60, 40, 250);     // flood, ≈ 5000 px
  const std::vector<Blob> kept = segmentAll(image, SegmentOptions{});
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_EQ(kept[0].area_px, 29);
  SegmentOptions big_ok;
  big_ok.max_area_px = 6000;
  EXPECT_EQ(segmentAll(image, big_ok).size(), 2u);
  SegmentOptions tiny_ok;
  tiny_ok.min_area_px = 1;
  EXPECT_EQ(segmentAll(image, tiny_ok).size(), 3u);
}

// ---------------------------------------------------------------------------------------------
// Degenerate images.

TEST(SegmentationEdgeCases, BlobsTouchingTheBorderAndTheLastColumns) {
  // Width 13: one full word and a five-pixel tail per row.
  Image image(13, 9, 0);
  for (const auto& [x, y] : std::vector<std::pair<int, int>>{
           {0, 0}, {1, 0}, {0, 1}, {12, 0}, {12, 8}, {11, 8}, {0, 8}, {7, 4}, {8, 4}}) {
    image.row(y)[x] = 210;
  }
  expectMatchesReference(image.view(), 100);
  const std::vector<Blob> blobs = segmentAll(image, acceptEverything(100));
  ASSERT_EQ(blobs.size(), 5u);
  EXPECT_EQ(blobs[0].area_px, 3);  // top-left corner
  EXPECT_EQ(blobs[1].min_x, 12);   // top-right corner
  EXPECT_EQ(blobs[2].area_px, 2);  // straddling the word boundary at x = 7|8
  EXPECT_EQ(blobs[3].min_y, 8);    // bottom-left corner
  EXPECT_EQ(blobs[4].area_px, 2);  // bottom-right corner
  // A ball cut by the border still yields the centroid of what is visible.
  Image cut = canvas(30, 30);
  drawDisc(cut, 0, 15, 5, 220);
  expectMatchesReference(cut.view(), 60);
  EXPECT_EQ(segmentAll(cut, SegmentOptions{}).size(), 1u);
}

TEST(SegmentationEdgeCases, AllSaturatedImage) {
  const Image white(64, 50, 255);
  const std::vector<Blob> blobs = segmentAll(white, acceptEverything(200));
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_EQ(blobs[0].area_px, 64 * 50);
  EXPECT_EQ(blobs[0].saturated_px, 64 * 50);
  EXPECT_EQ(blobs[0].peak, 255);
  EXPECT_NEAR(blobs[0].centroid_px.x(), 31.5, 1e-9);
  EXPECT_NEAR(blobs[0].centroid_px.y(), 24.5, 1e-9);
  EXPECT_DOUBLE_EQ(blobs[0].fill(), 1.0);
}

TEST(SegmentationEdgeCases, AllSaturatedImageAboveMaxArea) {
  const Image white(100, 100, 255);
  EXPECT_TRUE(segmentAll(white, SegmentOptions{}).empty());
}

TEST(SegmentationEdgeCases, AllDarkImageAndEmptyView) {
  EXPECT_TRUE(segmentAll(Image(64, 48, 0), acceptEverything(0)).empty());
  SegmentScratch scratch;
  std::vector<Blob> blobs(3);
  segment(ImageView{}, SegmentOptions{}, scratch, blobs);
  EXPECT_TRUE(blobs.empty()) << "output is cleared even for an empty image";
}

TEST(SegmentationEdgeCases, OnePixelImage) {
  const std::vector<Blob> lit = segmentAll(Image(1, 1, 90), acceptEverything(60));
  ASSERT_EQ(lit.size(), 1u);
  EXPECT_EQ(lit[0].area_px, 1);
  EXPECT_DOUBLE_EQ(lit[0].weight, 30.0);
  EXPECT_EQ(lit[0].centroid_px, Vec2(0, 0));
  EXPECT_TRUE(std::isfinite(lit[0].elongation()));
  EXPECT_TRUE(segmentAll(Image(1, 1, 60), acceptEverything(60)).empty());
}

// ---------------------------------------------------------------------------------------------
// Reuse of scratch and output.

TEST(SegmentationReuse, SecondCallWithTheSameScratchGivesIdenticalResults) {
  const std::vector<Spot> spots = spotGrid(7, Profile::kSoftDisc, 5, 4, 24, 11);
  RenderOptions noisy;
  noisy.noise_sigma = 2;
  const Image first = render(6 * 24, 5 * 24, spots, noisy);
  const Image second = spiral(33);

  SegmentScratch scratch;
  std::vector<Blob> a, b;
  segment(first.view(), spotOptions(), scratch, a);
  ASSERT_EQ(a.size(), spots.size());
  const auto* blob_storage = a.data();
  const auto* run_storage = scratch.run_start.data();
  const auto capacity = scratch.run_start.capacity();
  segment(first.view(), spotOptions(), scratch, a);
  EXPECT_EQ(a.data(), blob_storage) << "the output vector was reallocated";
  EXPECT_EQ(scratch.run_start.data(), run_storage) << "scratch was reallocated";
  EXPECT_EQ(scratch.run_start.capacity(), capacity);

  segment(second.view(), acceptEverything(100), scratch, b);  // different content in between
  std::vector<Blob> again;
  segment(first.view(), spotOptions(), scratch, again);
  const std::vector<Blob> fresh = segmentAll(first, spotOptions());
  ASSERT_EQ(again.size(), fresh.size());
  for (size_t i = 0; i < fresh.size(); ++i) {
    EXPECT_EQ(again[i].centroid_px, fresh[i].centroid_px);
    EXPECT_EQ(again[i].weight, fresh[i].weight);
    EXPECT_EQ(again[i].area_px, fresh[i].area_px);
    EXPECT_EQ(again[i].major_axis_px, fresh[i].major_axis_px);
    EXPECT_EQ(again[i].minor_axis_px, fresh[i].minor_axis_px);
    EXPECT_EQ(again[i].min_x, fresh[i].min_x);
    EXPECT_EQ(again[i].max_y, fresh[i].max_y);
  }
}

// ---------------------------------------------------------------------------------------------
// Options.

bool names(const Violations& violations, const std::string& key) {
  return std::any_of(violations.begin(), violations.end(),
                     [&](const Violation& v) { return v.key == key; });
}

TEST(SegmentOptionsValidate, DefaultsAreValid) { EXPECT_TRUE(SegmentOptions{}.validate().empty()); }

TEST(SegmentOptionsValidate, EachRuleNamesItsKey) {
  const auto violationsOf = [](auto change) {
    SegmentOptions options;
    change(options);
    return options.validate();
  };
  EXPECT_TRUE(names(violationsOf([](SegmentOptions& o) { o.threshold = 255; }), "threshold"));
  EXPECT_TRUE(names(violationsOf([](SegmentOptions& o) { o.threshold = -1; }), "threshold"));
  EXPECT_TRUE(violationsOf([](SegmentOptions& o) { o.threshold = 254; }).empty());
  EXPECT_TRUE(violationsOf([](SegmentOptions& o) { o.threshold = 0; }).empty());
  EXPECT_TRUE(names(violationsOf([](SegmentOptions& o) { o.min_area_px = 0; }), "min_area_px"));
  EXPECT_TRUE(names(violationsOf([](SegmentOptions& o) { o.max_area_px = 2; }), "max_area_px"));
  EXPECT_TRUE(violationsOf([](SegmentOptions& o) { o.max_area_px = 3; }).empty());
  EXPECT_TRUE(
      names(violationsOf([](SegmentOptions& o) { o.max_elongation = 0.9; }), "max_elongation"));
  EXPECT_TRUE(names(violationsOf([](SegmentOptions& o) { o.max_elongation = NAN; }),
                    "max_elongation"));
  EXPECT_TRUE(violationsOf([](SegmentOptions& o) { o.max_elongation = 1.0; }).empty());
  EXPECT_TRUE(names(violationsOf([](SegmentOptions& o) { o.min_fill = 0.0; }), "min_fill"));
  EXPECT_TRUE(names(violationsOf([](SegmentOptions& o) { o.min_fill = 1.01; }), "min_fill"));
  EXPECT_TRUE(names(violationsOf([](SegmentOptions& o) { o.min_fill = NAN; }), "min_fill"));
  EXPECT_TRUE(violationsOf([](SegmentOptions& o) { o.min_fill = 1.0; }).empty());
}

}  // namespace
}  // namespace fingertrack
