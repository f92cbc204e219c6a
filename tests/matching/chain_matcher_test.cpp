#include "fingertrack/matching/chain_matcher.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <iostream>
#include <numeric>
#include <random>

#include <gtest/gtest.h>

#include "../stereo/synthetic_rig.hpp"

namespace fingertrack {
namespace {

using testing::makeSyntheticRig;
using testing::uniformInBox;
using testing::visibleInAll;

/// An identified marker farther than this from its own true marker is an identity swap.
constexpr double kSwapDistance = 0.005;

/// Flexion of the random poses: α uniform in [min, max], β = ratio · α with the ratio uniform in
/// [2/3 · 0.85, 2/3 · 1.15] unless a range for β is given.
struct FlexionRange {
  double min_alpha_deg = 0.0;
  double max_alpha_deg = 90.0;
  double min_beta_deg = -1.0;
  double max_beta_deg = -1.0;
};

ChainPose randomChainPose(std::mt19937_64& rng, const FlexionRange& flexion = {}) {
  std::normal_distribution<double> normal(0.0, 1.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  ChainPose pose;
  const Quat orientation =
      Quat(normal(rng), normal(rng), normal(rng), normal(rng)).normalized();
  pose.T_world_base.linear() = orientation.toRotationMatrix();
  pose.T_world_base.translation() = uniformInBox(rng, Vec3(0.1, 0.1, 0.08));
  pose.alpha = degToRad(flexion.min_alpha_deg +
                        (flexion.max_alpha_deg - flexion.min_alpha_deg) * unit(rng));
  pose.beta = flexion.min_beta_deg < 0.0
                  ? 2.0 / 3.0 * pose.alpha * (0.85 + 0.3 * unit(rng))
                  : degToRad(flexion.min_beta_deg +
                             (flexion.max_beta_deg - flexion.min_beta_deg) * unit(rng));
  return pose;
}

struct SceneSpec {
  GloveModel true_glove;
  FlexionRange flexion;
  int spurious_per_image = 0;
  bool static_reflections = true;
  double pixel_noise_px = 0.1;
  /// lost[camera][marker]: the blob of that marker is missing in that camera.
  std::array<std::array<bool, kMarkerCount>, 2> lost{};
};

struct Scene {
  MarkerSet truth;
  std::array<std::vector<Vec2>, 2> pixels;
  /// Blob index of each marker in each camera, −1 where lost.
  std::array<std::array<int, kMarkerCount>, 2> marker_blob{};
};

/// Static specular points of the workspace: they triangulate like markers in every trial.
std::vector<Vec3> staticReflections() {
  std::mt19937_64 rng(99);
  std::vector<Vec3> points;
  for (int i = 0; i < 6; ++i) points.push_back(uniformInBox(rng, Vec3(0.25, 0.25, 0.15)));
  return points;
}

Scene makeScene(const Rig& rig, const SceneSpec& spec, std::mt19937_64& rng) {
  Scene scene;
  do {
    scene.truth = markerPositions(spec.true_glove, randomChainPose(rng, spec.flexion));
  } while (!std::all_of(scene.truth.begin(), scene.truth.end(),
                        [&](const Vec3& p) { return visibleInAll(rig, p, 3.0); }));
  std::normal_distribution<double> noise(0.0, spec.pixel_noise_px);
  for (int camera = 0; camera < 2; ++camera) {
    const CameraModel& model = rig.camera(camera).model;
    std::vector<Vec2> pixels;
    std::vector<int> marker_of_pixel;
    for (int marker = 0; marker < kMarkerCount; ++marker) {
      if (spec.lost[static_cast<size_t>(camera)][static_cast<size_t>(marker)]) continue;
      pixels.push_back(*rig.project(camera, scene.truth[static_cast<size_t>(marker)]) +
                       Vec2(noise(rng), noise(rng)));
      marker_of_pixel.push_back(marker);
    }
    for (const Vec3& reflection : spec.static_reflections ? staticReflections() : std::vector<Vec3>{}) {
      const std::optional<Vec2> pixel = rig.project(camera, reflection);
      if (!pixel || !model.inImage(*pixel)) continue;
      pixels.push_back(*pixel + Vec2(noise(rng), noise(rng)));
      marker_of_pixel.push_back(-1);
    }
    std::uniform_real_distribution<double> u(-0.5, model.width() - 0.5);
    std::uniform_real_distribution<double> v(-0.5, model.height() - 0.5);
    for (int i = 0; i < spec.spurious_per_image; ++i) {
      pixels.emplace_back(u(rng), v(rng));
      marker_of_pixel.push_back(-1);
    }
    // Blob order says nothing about identity.
    std::vector<int> order(pixels.size());
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    scene.marker_blob[static_cast<size_t>(camera)].fill(-1);
    for (size_t blob = 0; blob < order.size(); ++blob) {
      const int source = order[blob];
      scene.pixels[static_cast<size_t>(camera)].push_back(pixels[static_cast<size_t>(source)]);
      const int marker = marker_of_pixel[static_cast<size_t>(source)];
      if (marker >= 0) {
        scene.marker_blob[static_cast<size_t>(camera)][static_cast<size_t>(marker)] =
            static_cast<int>(blob);
      }
    }
  }
  return scene;
}

/// The tracking path from blob centroids to the chain, with its reusable buffers.
struct Reconstruction {
  std::array<std::vector<ImagePoint>, 2> points;
  std::vector<StereoCandidate> candidates;
  MatcherScratch scratch;

  ChainMatch run(const Rig& rig, const Scene& scene, const GloveModel& glove,
                 const std::optional<MarkerPrior>& prior = std::nullopt,
                 const MatcherOptions& options = {}) {
    for (int camera = 0; camera < 2; ++camera) {
      undistortPoints(rig.camera(camera).model, scene.pixels[static_cast<size_t>(camera)],
                      points[static_cast<size_t>(camera)]);
    }
    findStereoCandidates(rig, 0, 1, points[0], points[1], EpipolarOptions{}, candidates);
    return matchChain(glove, candidates, options, prior, scratch);
  }
};

struct Tally {
  int trials = 0;
  int full = 0;
  /// Identified markers farther than kSwapDistance from their own true marker.
  int swaps = 0;
  /// Identified markers nearer to another true marker than to their own.
  int identity_errors = 0;
  /// Chains whose p0 is the true p3 (base and tip exchanged).
  int reversed = 0;
  /// Identified markers whose candidate is not the pairing of that marker's own blobs.
  int wrong_blobs = 0;
  /// Trials in which every expected marker was identified (a marker not expected, being lost in
  /// one camera, may still be found through a ghost near it; swaps count it if it is off).
  int expected_set = 0;
  /// Identified markers that were not expected.
  int extra = 0;

  void add(const Scene& scene, const ChainMatch& match, const std::vector<StereoCandidate>& candidates,
           const std::array<bool, kMarkerCount>& expected) {
    ++trials;
    full += match.full() ? 1 : 0;
    bool same_set = true;
    for (int marker = 0; marker < kMarkerCount; ++marker) {
      same_set = same_set && (match.found(marker) || !expected[static_cast<size_t>(marker)]);
      extra += match.found(marker) && !expected[static_cast<size_t>(marker)] ? 1 : 0;
      if (!match.found(marker)) continue;
      const size_t m = static_cast<size_t>(marker);
      const StereoCandidate& c = candidates[static_cast<size_t>(match.candidate[m])];
      for (size_t other = 0; other < kMarkerCount; ++other) {
        if (other != m && (match.positions[m] - scene.truth[other]).norm() <
                              (match.positions[m] - scene.truth[m]).norm()) {
          ++identity_errors;
          break;
        }
      }
      if ((match.positions[m] - scene.truth[m]).norm() > kSwapDistance) ++swaps;
      if (c.blob_a != scene.marker_blob[0][m] || c.blob_b != scene.marker_blob[1][m]) {
        ++wrong_blobs;
      }
    }
    if (match.found(0) && (match.positions[0] - scene.truth[3]).norm() < kSwapDistance) {
      ++reversed;
    }
    expected_set += same_set ? 1 : 0;
  }

  void print(const char* label) const {
    std::cout << label << ": " << trials << " trials, full " << full << ", expected set "
              << expected_set << ", extra " << extra << ", swaps " << swaps
              << ", identity errors " << identity_errors << ", reversed " << reversed
              << ", wrong blobs " << wrong_blobs << "\n";
  }
};

constexpr std::array<bool, kMarkerCount> kAllMarkers{true, true, true, true};

TEST(ChainMatcher, FullChainsInClutterAreFoundWithoutIdentitySwaps) {
  const Rig rig = makeSyntheticRig();
  const GloveModel glove;
  std::mt19937_64 rng(21);
  Reconstruction reconstruction;
  Tally total;
  for (const int spurious : {0, 20, 50}) {
    SceneSpec spec;
    spec.spurious_per_image = spurious;
    Tally tally;
    for (int trial = 0; trial < 700; ++trial) {
      const Scene scene = makeScene(rig, spec, rng);
      const ChainMatch match = reconstruction.run(rig, scene, glove);
      tally.add(scene, match, reconstruction.candidates, kAllMarkers);
      total.add(scene, match, reconstruction.candidates, kAllMarkers);
    }
    tally.print(spurious == 0 ? "clutter 0" : spurious == 20 ? "clutter 20" : "clutter 50");
  }
  EXPECT_GE(total.full, static_cast<int>(std::ceil(0.999 * total.trials)));
  EXPECT_EQ(total.swaps, 0);
  EXPECT_EQ(total.reversed, 0);
}

TEST(ChainMatcher, LinkLengthOffByHalfAMillimetreIsStillFound) {
  const Rig rig = makeSyntheticRig();
  const GloveModel nominal;
  std::mt19937_64 rng(22);
  Reconstruction reconstruction;
  Tally tally;
  for (int link = 0; link < 3; ++link) {
    for (const double error : {-0.0005, 0.0005}) {
      SceneSpec spec;
      spec.spurious_per_image = 20;
      spec.true_glove.link_lengths[static_cast<size_t>(link)] += error;
      for (int trial = 0; trial < 200; ++trial) {
        const Scene scene = makeScene(rig, spec, rng);
        tally.add(scene, reconstruction.run(rig, scene, nominal), reconstruction.candidates,
                  kAllMarkers);
      }
    }
  }
  tally.print("link length off by 0.5 mm");
  EXPECT_GE(tally.full, static_cast<int>(std::ceil(0.995 * tally.trials)));
  EXPECT_EQ(tally.swaps, 0);
}

MarkerPrior noisyPrior(const MarkerSet& truth, double sigma, std::mt19937_64& rng) {
  std::normal_distribution<double> noise(0.0, sigma);
  MarkerPrior prior;
  for (size_t m = 0; m < kMarkerCount; ++m) {
    prior.positions[m] = truth[m] + Vec3(noise(rng), noise(rng), noise(rng));
    prior.valid[m] = true;
  }
  return prior;
}

TEST(ChainMatcher, PartialChainsWithAPriorReportTheRightIdentities) {
  const Rig rig = makeSyntheticRig();
  const GloveModel glove;
  std::mt19937_64 rng(23);
  std::uniform_int_distribution<int> any_marker(0, kMarkerCount - 1);
  Reconstruction reconstruction;
  enum Loss { kSameMarkerInBoth, kOneDifferentMarkerInEach, kTwoInOneCamera };
  for (const Loss loss : {kSameMarkerInBoth, kOneDifferentMarkerInEach, kTwoInOneCamera}) {
    Tally tally;
    for (int trial = 0; trial < 500; ++trial) {
      SceneSpec spec;
      spec.spurious_per_image = 20;
      const int first = any_marker(rng);
      int second = any_marker(rng);
      while (loss != kSameMarkerInBoth && second == first) second = any_marker(rng);
      const int camera = trial % 2;
      switch (loss) {
        case kSameMarkerInBoth:
          spec.lost[0][static_cast<size_t>(first)] = spec.lost[1][static_cast<size_t>(first)] = true;
          break;
        case kOneDifferentMarkerInEach:
          spec.lost[static_cast<size_t>(camera)][static_cast<size_t>(first)] = true;
          spec.lost[static_cast<size_t>(1 - camera)][static_cast<size_t>(second)] = true;
          break;
        case kTwoInOneCamera:
          spec.lost[static_cast<size_t>(camera)][static_cast<size_t>(first)] = true;
          spec.lost[static_cast<size_t>(camera)][static_cast<size_t>(second)] = true;
          break;
      }
      std::array<bool, kMarkerCount> expected{};
      for (size_t m = 0; m < kMarkerCount; ++m) expected[m] = !spec.lost[0][m] && !spec.lost[1][m];
      const Scene scene = makeScene(rig, spec, rng);
      const ChainMatch match =
          reconstruction.run(rig, scene, glove, noisyPrior(scene.truth, 0.001, rng));
      tally.add(scene, match, reconstruction.candidates, expected);
    }
    tally.print(loss == kSameMarkerInBoth           ? "one marker lost in both cameras"
                : loss == kOneDifferentMarkerInEach ? "a different marker lost in each camera"
                                                    : "two markers lost in one camera");
    // A ghost made of the remaining blobs of the two lost markers can sit a few millimetres
    // from one of them when their rays nearly meet; it is never another marker.
    EXPECT_LE(tally.swaps, 2);
    EXPECT_EQ(tally.identity_errors, 0);
    EXPECT_EQ(tally.full, 0);
    EXPECT_GE(tally.expected_set, static_cast<int>(std::ceil(0.99 * tally.trials)));
  }
}

TEST(ChainMatcher, WithoutAPriorOnlyUnambiguousTriplesAreReported) {
  const Rig rig = makeSyntheticRig();
  const GloveModel glove;
  std::mt19937_64 rng(24);
  Reconstruction reconstruction;
  struct Case {
    const char* label;
    int lost_marker;
    FlexionRange flexion;
    /// Whether the three visible markers identify themselves by their link lengths.
    bool identifiable;
  };
  // p0 p1 p2 always reads one way (|p0 − p2| > 44 mm + tolerance). p1 p2 p3 does too when the
  // tip is bent (β ≳ 52°); with a straighter tip |p1 − p3| ≈ 44 mm and p3 → p1 → p2 fits
  // p0 → p1 → p2 as well.
  const std::array<Case, 3> cases{
      Case{"no prior, tip lost", 3, {}, true},
      Case{"no prior, base lost, tip bent", 0, {60.0, 90.0, 55.0, 70.0}, true},
      Case{"no prior, base lost, tip straight", 0, {0.0, 40.0, 0.0, 40.0}, false}};
  for (const Case& c : cases) {
    Tally tally;
    for (int trial = 0; trial < 400; ++trial) {
      SceneSpec spec;
      spec.flexion = c.flexion;
      spec.static_reflections = false;
      spec.spurious_per_image = trial % 2 == 0 ? 0 : 20;
      spec.lost[0][static_cast<size_t>(c.lost_marker)] = true;
      spec.lost[1][static_cast<size_t>(c.lost_marker)] = true;
      std::array<bool, kMarkerCount> expected{};
      if (c.identifiable) {
        expected = kAllMarkers;
        expected[static_cast<size_t>(c.lost_marker)] = false;
      }
      const Scene scene = makeScene(rig, spec, rng);
      tally.add(scene, reconstruction.run(rig, scene, glove), reconstruction.candidates, expected);
    }
    tally.print(c.label);
    EXPECT_EQ(tally.swaps, 0) << c.label;
    EXPECT_EQ(tally.extra, 0) << c.label;
    EXPECT_GE(tally.expected_set, static_cast<int>(std::ceil(0.99 * tally.trials))) << c.label;
  }
}

// ---- Hand-built candidate sets: the matcher on its own.

std::vector<StereoCandidate> candidatesAt(std::span<const Vec3> points) {
  std::vector<StereoCandidate> candidates;
  for (size_t i = 0; i < points.size(); ++i) {
    StereoCandidate c;
    c.blob_a = c.blob_b = static_cast<int>(i);
    c.p_world = points[i];
    c.reprojection_rms_px = 0.1;
    candidates.push_back(c);
  }
  return candidates;
}

std::vector<Vec3> withNoise(const MarkerSet& markers, double sigma, std::mt19937_64& rng) {
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<Vec3> points;
  for (const Vec3& p : markers) points.push_back(p + Vec3(noise(rng), noise(rng), noise(rng)));
  return points;
}

/// Markers of a finger flexed by α, β at the world origin, base frame aligned with the world.
MarkerSet flexedMarkers(const GloveModel& glove, double alpha_deg, double beta_deg) {
  ChainPose pose;
  pose.alpha = degToRad(alpha_deg);
  pose.beta = degToRad(beta_deg);
  return markerPositions(glove, pose);
}

/// Marker m is candidate m.
constexpr std::array<int, kMarkerCount> kInOrder{0, 1, 2, 3};

/// Every identified marker lies within kSwapDistance of its counterpart in `markers`.
bool sameMarkers(const ChainMatch& match, const MarkerSet& markers) {
  for (size_t m = 0; m < kMarkerCount; ++m) {
    if (match.candidate[m] >= 0 && (match.positions[m] - markers[m]).norm() > kSwapDistance) {
      return false;
    }
  }
  return true;
}


TEST(ChainMatcher, ReversedCandidateOrderStillYieldsBaseToTip) {
  const GloveModel glove;
  std::mt19937_64 rng(25);
  MatcherScratch scratch;
  for (int trial = 0; trial < 200; ++trial) {
    const MarkerSet truth = markerPositions(glove, randomChainPose(rng));
    const std::vector<Vec3> reversed{truth[3], truth[2], truth[1], truth[0]};
    const ChainMatch match = matchChain(glove, candidatesAt(reversed), {}, std::nullopt, scratch);
    ASSERT_TRUE(match.full());
    EXPECT_EQ(match.candidate, (std::array<int, kMarkerCount>{3, 2, 1, 0}));
    for (size_t m = 0; m < kMarkerCount; ++m) EXPECT_EQ(match.positions[m], truth[m]);
  }
}

TEST(ChainMatcher, PointsAtLinkLengthsFromTheTipDoNotShiftTheChain) {
  const GloveModel glove;
  std::mt19937_64 rng(26);
  MatcherScratch scratch;
  int placed = 0;
  int full = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const ChainPose pose = randomChainPose(rng);
    const MarkerSet truth = markerPositions(glove, pose);
    std::vector<Vec3> points = withNoise(truth, 0.0002, rng);
    const Mat3& base_rotation = pose.T_world_base.linear();
    // One point exactly at a link length from p3: continuing the bend, straight on, out of plane.
    for (const double length : glove.link_lengths) {
      for (const Vec3& direction :
           {Vec3(rotationZ(pose.alpha + pose.beta + 0.3) * Vec3::UnitX()),
            Vec3(rotationZ(pose.alpha + pose.beta) * Vec3::UnitX()), Vec3(Vec3::UnitZ())}) {
        points.push_back(truth[3] + base_rotation * (length * direction));
        const ChainMatch match = matchChain(glove, candidatesAt(points), {}, std::nullopt, scratch);
        // Either the chain as it is, or (when the extra point completes a second plausible
        // chain, e.g. through p0 → p3 of a fully curled finger) fewer markers: never a shift.
        EXPECT_TRUE(sameMarkers(match, truth));
        EXPECT_TRUE(std::all_of(match.candidate.begin(), match.candidate.end(),
                                [](int c) { return c < kMarkerCount; }));
        ++placed;
        full += match.candidate == kInOrder ? 1 : 0;
        points.pop_back();
      }
    }
  }
  std::cout << "point at a link length from the tip: full chain in " << full << " of " << placed
            << " cases\n";
  EXPECT_GE(full, 0.95 * placed);
}

TEST(ChainMatcher, AnAlternativeTipIsResolvedByThePriorAndNeverMovesTheBase) {
  const GloveModel glove;
  std::mt19937_64 rng(27);
  MatcherScratch scratch;
  int tip_left_open = 0;
  for (int trial = 0; trial < 300; ++trial) {
    const ChainPose pose = randomChainPose(rng);
    const MarkerSet truth = markerPositions(glove, pose);
    std::vector<Vec3> points = withNoise(truth, 0.0002, rng);
    // Exactly one link from p2, in the plane and bent 25° further: a perfect fake tip 8.7 mm away.
    ChainPose bent = pose;
    bent.beta += degToRad(25.0);
    points.push_back(markerPositions(glove, bent)[3]);
    const std::vector<StereoCandidate> candidates = candidatesAt(points);

    const ChainMatch blind = matchChain(glove, candidates, {}, std::nullopt, scratch);
    EXPECT_EQ(blind.candidate[0], 0);
    EXPECT_EQ(blind.candidate[1], 1);
    EXPECT_EQ(blind.candidate[2], 2);
    // Without a prior the two tips are equally good: usually the tip is left unidentified.
    EXPECT_TRUE(blind.candidate[3] == -1 || blind.candidate[3] == 3 || blind.candidate[3] == 4);
    tip_left_open += blind.candidate[3] == -1 ? 1 : 0;

    const ChainMatch guided =
        matchChain(glove, candidates, {}, noisyPrior(truth, 0.001, rng), scratch);
    EXPECT_EQ(guided.candidate, kInOrder);
  }
  std::cout << "alternative tip without a prior: tip left unidentified in " << tip_left_open
            << " of 300 trials\n";
  EXPECT_GE(tip_left_open, 270);
}

TEST(ChainMatcher, AMirroredChainIsNeverMixedWithTheRealOne) {
  const GloveModel glove;
  int blind_identified = 0;
  std::mt19937_64 rng(28);
  std::normal_distribution<double> normal(0.0, 1.0);
  MatcherScratch scratch;
  for (int trial = 0; trial < 300; ++trial) {
    const MarkerSet truth = markerPositions(glove, randomChainPose(rng));
    // Mirror plane through a point 2–6 cm from p0 (the table under the hand, a shiny surface).
    const Vec3 normal_dir = Vec3(normal(rng), normal(rng), normal(rng)).normalized();
    const Vec3 plane_point = truth[0] + (0.02 + 0.04 * (trial % 5) / 4.0) * normal_dir;
    MarkerSet mirrored;
    for (size_t m = 0; m < kMarkerCount; ++m) {
      mirrored[m] = truth[m] - 2.0 * normal_dir.dot(truth[m] - plane_point) * normal_dir;
    }
    std::vector<Vec3> points = withNoise(truth, 0.0002, rng);
    const std::vector<Vec3> mirror_points = withNoise(mirrored, 0.0002, rng);
    points.insert(points.end(), mirror_points.begin(), mirror_points.end());
    const std::vector<StereoCandidate> candidates = candidatesAt(points);

    // Without a prior: markers of one copy only, each in its own place, or nothing.
    const ChainMatch blind = matchChain(glove, candidates, {}, std::nullopt, scratch);
    if (blind.foundCount() > 0) {
      EXPECT_TRUE(sameMarkers(blind, truth) || sameMarkers(blind, mirrored));
      ++blind_identified;
    }
    const ChainMatch guided = matchChain(glove, candidates, {}, noisyPrior(truth, 0.001, rng), scratch);
    EXPECT_TRUE(guided.full());
    EXPECT_TRUE(sameMarkers(guided, truth));
    const ChainMatch misguided =
        matchChain(glove, candidates, {}, noisyPrior(mirrored, 0.001, rng), scratch);
    EXPECT_TRUE(misguided.full());
    EXPECT_TRUE(sameMarkers(misguided, mirrored));
  }
  std::cout << "mirrored chain, no prior: markers identified in " << blind_identified
            << " of 300 trials\n";
}

TEST(ChainMatcher, ConcaveOrNonPlanarChainsAreNotFullChains) {
  const GloveModel glove;
  MatcherScratch scratch;
  // Bent back at the last joint: the polygon is not convex.
  const MarkerSet zigzag = flexedMarkers(glove, 40.0, -30.0);
  EXPECT_FALSE(matchChain(glove, candidatesAt(zigzag), {}, std::nullopt, scratch).full());

  MarkerSet twisted = flexedMarkers(glove, 40.0, 25.0);
  // The last link turned 45° out of the finger plane: every link length is still exact.
  const Vec3 in_plane = (twisted[3] - twisted[2]).normalized();
  twisted[3] = twisted[2] + glove.link_lengths[2] * (std::cos(kPi / 4) * in_plane +
                                                     std::sin(kPi / 4) * Vec3::UnitZ());
  EXPECT_FALSE(matchChain(glove, candidatesAt(twisted), {}, std::nullopt, scratch).full());

  // A straight finger with noise is accepted (its turns have random signs).
  std::mt19937_64 rng(29);
  for (int trial = 0; trial < 100; ++trial) {
    const std::vector<Vec3> straight = withNoise(flexedMarkers(glove, 0.0, 0.0), 0.0003, rng);
    EXPECT_EQ(matchChain(glove, candidatesAt(straight), {}, std::nullopt, scratch).candidate,
              kInOrder);
  }
}

TEST(ChainMatcher, ABlobIsUsedAtMostOnce) {
  const GloveModel glove;
  MatcherScratch scratch;
  const MarkerSet truth = flexedMarkers(glove, 30.0, 20.0);
  std::vector<Vec3> points(truth.begin(), truth.end());
  points[3] += Vec3(0.0006, -0.0004, 0.0);  // the real tip, slightly noisy
  points.push_back(truth[3]);              // a perfect tip made from p2's blob of camera a
  std::vector<StereoCandidate> candidates = candidatesAt(points);
  candidates[4].blob_a = candidates[2].blob_a;
  EXPECT_EQ(matchChain(glove, candidates, {}, std::nullopt, scratch).candidate, kInOrder);

  candidates.erase(candidates.begin() + 3);  // only the impostor is left
  const ChainMatch match = matchChain(glove, candidates, {}, std::nullopt, scratch);
  EXPECT_FALSE(match.full());
  if (match.found(3)) {
    EXPECT_NE(match.candidate[3], 3);
  }
}

TEST(ChainMatcher, AmbiguousTriplesNeedAPrior) {
  // The last two links differ by less than two tolerances: p1 p2 p3 read backwards also fits.
  GloveModel glove;
  glove.link_lengths = {0.044, 0.024, 0.022};
  MatcherScratch scratch;
  const MarkerSet truth = flexedMarkers(glove, 35.0, 25.0);
  const std::vector<Vec3> tip_side{truth[1], truth[2], truth[3]};
  const ChainMatch dbg = matchChain(glove, candidatesAt(tip_side), {}, std::nullopt, scratch);
  std::cout << dbg.candidate[0] << dbg.candidate[1] << dbg.candidate[2] << dbg.candidate[3] << "\n";
  EXPECT_EQ(matchChain(glove, candidatesAt(tip_side), {}, std::nullopt, scratch).foundCount(), 0);

  std::mt19937_64 rng(30);
  const ChainMatch guided =
      matchChain(glove, candidatesAt(tip_side), {}, noisyPrior(truth, 0.002, rng), scratch);
  EXPECT_EQ(guided.candidate, (std::array<int, kMarkerCount>{-1, 0, 1, 2}));

  // p0 p1 p2 is unambiguous even for this glove.
  const std::vector<Vec3> base_side{truth[2], truth[0], truth[1]};
  EXPECT_EQ(matchChain(glove, candidatesAt(base_side), {}, std::nullopt, scratch).candidate,
            (std::array<int, kMarkerCount>{1, 2, 0, -1}));
}

TEST(ChainMatcher, APriorGatesCandidatesAndPartialIdentitiesNeedIt) {
  const GloveModel glove;
  MatcherScratch scratch;
  const MarkerSet truth = flexedMarkers(glove, 50.0, 33.0);
  const std::vector<StereoCandidate> candidates = candidatesAt(truth);
  MarkerPrior far_prior;
  for (size_t m = 0; m < kMarkerCount; ++m) {
    far_prior.positions[m] = truth[m] + Vec3(0.03, 0, 0);
    far_prior.valid[m] = true;
  }
  EXPECT_EQ(matchChain(glove, candidates, {}, far_prior, scratch).foundCount(), 0);
  // Markers the predictor does not trust are not gated.
  far_prior.valid = {false, false, false, false};
  EXPECT_EQ(matchChain(glove, candidates, {}, far_prior, scratch).candidate, kInOrder);
  // Two markers, non-adjacent, identified by the prior alone; lost ones stay −1.
  const std::vector<Vec3> two{truth[2], truth[0]};
  std::mt19937_64 rng(31);
  const MarkerPrior prior = noisyPrior(truth, 0.002, rng);
  const ChainMatch match = matchChain(glove, candidatesAt(two), {}, prior, scratch);
  EXPECT_EQ(match.candidate, (std::array<int, kMarkerCount>{1, -1, 0, -1}));
  EXPECT_EQ(match.positions[1], Vec3::Zero());
  MatcherOptions three_at_least;
  three_at_least.min_partial_markers = 3;
  EXPECT_EQ(matchChain(glove, candidatesAt(two), three_at_least, prior, scratch).foundCount(), 0);
}

TEST(ChainMatcher, IsAPureFunctionAndReusesItsScratch) {
  const GloveModel glove;
  std::mt19937_64 rng(32);
  const MarkerSet truth = markerPositions(glove, randomChainPose(rng));
  std::vector<Vec3> points = withNoise(truth, 0.0002, rng);
  for (int i = 0; i < 30; ++i) points.push_back(truth[0] + uniformInBox(rng, Vec3(0.3, 0.3, 0.3)));
  std::vector<StereoCandidate> candidates = candidatesAt(points);
  candidates.push_back(candidates[1]);
  candidates.back().p_world.x() = std::nan("");
  candidates.back().blob_a = candidates.back().blob_b = 1000;

  MatcherScratch scratch;
  const ChainMatch first = matchChain(glove, candidates, {}, std::nullopt, scratch);
  ASSERT_TRUE(first.full());
  EXPECT_EQ(first.candidate, kInOrder);
  for (const Vec3& p : first.positions) EXPECT_TRUE(p.allFinite());
  const auto* cells = scratch.cells.data();
  const auto* edges = scratch.edges.data();
  const auto* targets = scratch.link_targets[0].data();
  // A different problem in between must not change the answer to the first one.
  const MarkerSet other = markerPositions(glove, randomChainPose(rng));
  matchChain(glove, candidatesAt(other), {}, std::nullopt, scratch);
  const ChainMatch again = matchChain(glove, candidates, {}, std::nullopt, scratch);
  EXPECT_EQ(again.candidate, first.candidate);
  EXPECT_EQ(again.cost, first.cost);
  EXPECT_EQ(scratch.cells.data(), cells);
  EXPECT_EQ(scratch.edges.data(), edges);
  EXPECT_EQ(scratch.link_targets[0].data(), targets);

  EXPECT_EQ(matchChain(glove, {}, {}, std::nullopt, scratch).foundCount(), 0);
}

TEST(ChainMatcher, NeighbourGraphHoldsEveryPairAtALinkLengthOnce) {
  const GloveModel glove;
  const MatcherOptions options;
  std::mt19937_64 rng(33);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  MatcherScratch scratch;
  for (int trial = 0; trial < 20; ++trial) {
    // Dense clouds around the origin (cells of both signs), with repeated points and pairs
    // placed at exactly a link length across cell borders.
    std::vector<Vec3> points;
    for (int i = 0; i < 300; ++i) points.push_back(uniformInBox(rng, Vec3(0.12, 0.12, 0.12)));
    for (int i = 0; i < 30; ++i) {
      const Vec3 direction = uniformInBox(rng, Vec3(1, 1, 1)).normalized();
      const double length = glove.link_lengths[static_cast<size_t>(i % 3)];
      points.push_back(points[static_cast<size_t>(i)] + length * direction);
      points.push_back(points[static_cast<size_t>(i)]);
    }
    const std::vector<StereoCandidate> candidates = candidatesAt(points);
    matchChain(glove, candidates, options, std::nullopt, scratch);

    std::vector<std::array<int, 3>> expected;
    for (size_t i = 0; i < points.size(); ++i) {
      for (size_t j = i + 1; j < points.size(); ++j) {
        for (int link = 0; link < 3; ++link) {
          if (std::abs((points[i] - points[j]).norm() -
                       glove.link_lengths[static_cast<size_t>(link)]) <= options.length_tolerance) {
            expected.push_back({static_cast<int>(i), static_cast<int>(j), link});
          }
        }
      }
    }
    std::vector<std::array<int, 3>> found;
    for (const MatcherScratch::Edge& edge : scratch.edges) {
      found.push_back({std::min(edge.from, edge.to), std::max(edge.from, edge.to), edge.link});
    }
    std::sort(found.begin(), found.end());
    ASSERT_GT(expected.size(), 100u);
    EXPECT_EQ(found, expected);
  }
}

TEST(ChainMatcher, TheFocusedCandidateSearchGivesTheSameMatchAsEveryCandidate) {
  // The tracker drops, before their exact triangulation, the pairings that are neither a link
  // length from another nor near a predicted marker (CandidateFocus). The matcher must not
  // notice: the same markers, from the same blobs, at the same positions, with and without a
  // prior, whole chains and partial ones, from no clutter to 200 blobs per image.
  const Rig rig = makeSyntheticRig();
  const StereoPairGeometry geometry(rig, 0, 1);
  const GloveModel glove;
  const MatcherOptions options;
  std::mt19937_64 rng(31);
  std::uniform_int_distribution<int> any_marker(0, kMarkerCount - 1);
  StereoScratch stereo_scratch;
  MatcherScratch scratch_all, scratch_focused;
  std::array<std::vector<ImagePoint>, 2> points;
  std::vector<StereoCandidate> all, focused;
  size_t all_total = 0, focused_total = 0;
  int found_total = 0;
  for (const int spurious : {0, 20, 50, 200}) {
    for (int trial = 0; trial < 150; ++trial) {
      SceneSpec spec;
      spec.spurious_per_image = spurious;
      if (trial % 3 == 1) spec.lost[static_cast<size_t>(trial % 2)][static_cast<size_t>(any_marker(rng))] = true;
      if (trial % 3 == 2) {
        spec.lost[0][static_cast<size_t>(any_marker(rng))] = true;
        spec.lost[1][static_cast<size_t>(any_marker(rng))] = true;
      }
      const Scene scene = makeScene(rig, spec, rng);
      for (int camera = 0; camera < 2; ++camera) {
        undistortPoints(rig.camera(camera).model, scene.pixels[static_cast<size_t>(camera)],
                        points[static_cast<size_t>(camera)]);
      }
      std::optional<MarkerPrior> prior;
      std::vector<Vec3> predicted;
      if (trial % 2 == 0) {
        prior = noisyPrior(scene.truth, 0.002, rng);
        prior->valid[static_cast<size_t>(any_marker(rng))] = trial % 4 != 0;
        for (size_t m = 0; m < kMarkerCount; ++m) {
          if (prior->valid[m]) predicted.push_back(prior->positions[m]);
        }
      }
      findStereoCandidates(geometry, points[0], points[1], EpipolarOptions{}, stereo_scratch, all);
      const CandidateFocus focus = candidateFocus(glove, options, predicted);
      findStereoCandidates(geometry, points[0], points[1], EpipolarOptions{}, focus, stereo_scratch, focused);
      const ChainMatch from_all = matchChain(glove, all, options, prior, scratch_all);
      const ChainMatch from_focused = matchChain(glove, focused, options, prior, scratch_focused);
      ASSERT_EQ(from_focused.foundCount(), from_all.foundCount()) << spurious << " spurious, trial " << trial;
      for (size_t m = 0; m < kMarkerCount; ++m) {
        ASSERT_EQ(from_focused.found(static_cast<int>(m)), from_all.found(static_cast<int>(m)));
        if (!from_all.found(static_cast<int>(m))) continue;
        EXPECT_EQ(from_focused.positions[m], from_all.positions[m]);
        const StereoCandidate& a = all[static_cast<size_t>(from_all.candidate[m])];
        const StereoCandidate& f = focused[static_cast<size_t>(from_focused.candidate[m])];
        EXPECT_EQ(f.blob_a, a.blob_a);
        EXPECT_EQ(f.blob_b, a.blob_b);
      }
      all_total += all.size();
      focused_total += focused.size();
      found_total += from_all.foundCount();
    }
  }
  EXPECT_GT(found_total, 4 * 600 / 2);  // chains were found: the comparison is not vacuous
  EXPECT_LT(focused_total, all_total / 2) << "all " << all_total << ", focused " << focused_total;
}

TEST(MatcherOptions, DefaultsAreValidAndBadValuesAreNamed) {
  EXPECT_TRUE(MatcherOptions{}.validate().empty());
  MatcherOptions options;
  options.length_tolerance = 0.0;
  options.min_partial_markers = 1;
  const Violations violations = options.validate();
  ASSERT_EQ(violations.size(), 2u);
  EXPECT_EQ(violations[0].key, "length_tolerance");
  EXPECT_EQ(violations[1].key, "min_partial_markers");
}

}  // namespace
}  // namespace fingertrack
