// The bucketed findStereoCandidates against the loop over every pair it replaced (kept here as
// the reference, with the public two-view triangulation and the depth test after it): the same
// candidates, bit for bit, in the same order. The search itself reuses per-point work, drops
// pairs early by depth and may be given a StereoPairGeometry built once; none of it may change
// the result.
#include <algorithm>
#include <array>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "fingertrack/stereo/epipolar.hpp"
#include "synthetic_rig.hpp"

namespace fingertrack {
namespace {

using testing::makeSyntheticRig;
using testing::RigCase;
using testing::rigCases;
using testing::SyntheticRigSpec;

/// The implementation before the bucketing: every point of a against every point of b.
void referenceCandidates(const Rig& rig, CameraIndex a, CameraIndex b,
                         std::span<const ImagePoint> points_a, std::span<const ImagePoint> points_b,
                         const EpipolarOptions& options, std::vector<StereoCandidate>& out) {
  out.clear();
  const Mat3 essential_ab = rig.essential(a, b);
  const CameraModel& camera_b = rig.camera(b).model;
  const auto depth_allowed = [&](CameraIndex camera, const Vec3& p_world) {
    const Pose3 T_cam_world = rig.camera(camera).T_world_cam.inverse(Eigen::Isometry);
    const double depth = T_cam_world.linear().row(2).dot(p_world) + T_cam_world.translation().z();
    return depth >= options.min_depth && depth <= options.max_depth;
  };
  const StereoPairGeometry pair(rig, a, b);
  for (size_t i = 0; i < points_a.size(); ++i) {
    for (size_t j = 0; j < points_b.size(); ++j) {
      const std::optional<double> distance_px =
          epipolarDistancePx(camera_b, essential_ab, points_a[i], points_b[j]);
      if (!distance_px || *distance_px > options.band_px) continue;
      double rms_px = 0.0;
      const std::optional<Vec3> p_world = triangulateTwoView(pair, points_a[i], points_b[j], &rms_px);
      if (!p_world || !(rms_px <= options.max_reprojection_px)) continue;
      if (!depth_allowed(a, *p_world) || !depth_allowed(b, *p_world)) continue;
      out.push_back({a, b, static_cast<int>(i), static_cast<int>(j), *p_world, *distance_px,
                     rms_px});
    }
  }
}

void expectSame(const std::vector<StereoCandidate>& expected,
                const std::vector<StereoCandidate>& actual, const char* what) {
  ASSERT_EQ(actual.size(), expected.size()) << what;
  for (size_t k = 0; k < expected.size(); ++k) {
    EXPECT_EQ(actual[k].camera_a, expected[k].camera_a) << what << " #" << k;
    EXPECT_EQ(actual[k].camera_b, expected[k].camera_b) << what << " #" << k;
    EXPECT_EQ(actual[k].blob_a, expected[k].blob_a) << what << " #" << k;
    EXPECT_EQ(actual[k].blob_b, expected[k].blob_b) << what << " #" << k;
    EXPECT_EQ(actual[k].p_world, expected[k].p_world) << what << " #" << k;
    EXPECT_EQ(actual[k].epipolar_distance_px, expected[k].epipolar_distance_px) << what;
    EXPECT_EQ(actual[k].reprojection_rms_px, expected[k].reprojection_rms_px) << what;
  }
}

/// Uniform pixels over the whole image, plus the corners and edge midpoints.
std::vector<ImagePoint> randomPoints(const CameraModel& camera, int count, std::mt19937_64& rng) {
  const double width = camera.intrinsics().width_px;
  const double height = camera.intrinsics().height_px;
  std::uniform_real_distribution<double> x(0.0, width - 1.0), y(0.0, height - 1.0);
  std::vector<Vec2> pixels;
  for (int k = 0; k < count; ++k) pixels.emplace_back(x(rng), y(rng));
  for (const double u : {0.0, 0.5 * width, width - 1.0}) {
    for (const double v : {0.0, 0.5 * height, height - 1.0}) pixels.emplace_back(u, v);
  }
  std::shuffle(pixels.begin(), pixels.end(), rng);
  std::vector<ImagePoint> points;
  undistortPoints(camera, pixels, points);
  return points;
}

/// Markers of a hand-sized cloud seen by both cameras (with pixel noise), among random blobs.
void simulatedPoints(const Rig& rig, CameraIndex a, CameraIndex b, int markers, int spurious,
                     std::mt19937_64& rng, std::vector<ImagePoint>& points_a,
                     std::vector<ImagePoint>& points_b) {
  std::normal_distribution<double> noise(0.0, 0.3);
  std::vector<Vec2> pixels_a, pixels_b;
  while (static_cast<int>(pixels_a.size()) < markers) {
    const Vec3 p = testing::uniformInBox(rng, Vec3(0.25, 0.25, 0.2));
    const std::optional<Vec2> pa = rig.project(a, p);
    const std::optional<Vec2> pb = rig.project(b, p);
    if (!pa || !pb || !rig.camera(a).model.inImage(*pa, 0.0) ||
        !rig.camera(b).model.inImage(*pb, 0.0)) {
      continue;
    }
    pixels_a.push_back(*pa + Vec2(noise(rng), noise(rng)));
    pixels_b.push_back(*pb + Vec2(noise(rng), noise(rng)));
  }
  std::vector<ImagePoint> clutter = randomPoints(rig.camera(a).model, spurious, rng);
  for (const ImagePoint& point : clutter) pixels_a.push_back(point.pixel);
  clutter = randomPoints(rig.camera(b).model, spurious, rng);
  for (const ImagePoint& point : clutter) pixels_b.push_back(point.pixel);
  std::shuffle(pixels_a.begin(), pixels_a.end(), rng);
  std::shuffle(pixels_b.begin(), pixels_b.end(), rng);
  undistortPoints(rig.camera(a).model, pixels_a, points_a);
  undistortPoints(rig.camera(b).model, pixels_b, points_b);
}

TEST(BucketedCandidates, SameAsEveryPairOnRandomPointsIncludingImageEdges) {
  std::mt19937_64 rng(7);
  StereoScratch scratch;
  std::vector<StereoCandidate> expected, actual;
  size_t total = 0;
  for (const RigCase& c : rigCases()) {
    for (const int count : {0, 1, 5, 50, 300}) {
      for (const double band_px : {0.5, 2.0, 20.0}) {
        EpipolarOptions options;
        options.band_px = band_px;
        options.max_reprojection_px = band_px;
        const std::vector<ImagePoint> points_a = randomPoints(c.rig.camera(c.a).model, count, rng);
        const std::vector<ImagePoint> points_b = randomPoints(c.rig.camera(c.b).model, count, rng);
        referenceCandidates(c.rig, c.a, c.b, points_a, points_b, options, expected);
        findStereoCandidates(c.rig, c.a, c.b, points_a, points_b, options, scratch, actual);
        expectSame(expected, actual, c.name);
        total += expected.size();
      }
    }
  }
  EXPECT_GT(total, 1000u);  // the comparison is not vacuous
}

TEST(BucketedCandidates, SameAsEveryPairOnSimulatedMarkersAmongClutter) {
  std::mt19937_64 rng(8);
  StereoScratch scratch;
  std::vector<ImagePoint> points_a, points_b;
  std::vector<StereoCandidate> expected, actual;
  for (const RigCase& c : rigCases()) {
    const StereoPairGeometry geometry(c.rig, c.a, c.b);
    for (const int spurious : {0, 20, 50, 200}) {
      simulatedPoints(c.rig, c.a, c.b, 4, spurious, rng, points_a, points_b);
      referenceCandidates(c.rig, c.a, c.b, points_a, points_b, EpipolarOptions{}, expected);
      findStereoCandidates(c.rig, c.a, c.b, points_a, points_b, EpipolarOptions{}, scratch, actual);
      expectSame(expected, actual, c.name);
      // The per-thread-scratch overload and the one with the geometry built once are the same
      // function.
      findStereoCandidates(c.rig, c.a, c.b, points_a, points_b, EpipolarOptions{}, actual);
      expectSame(expected, actual, c.name);
      findStereoCandidates(geometry, points_a, points_b, EpipolarOptions{}, scratch, actual);
      expectSame(expected, actual, c.name);
      if (c.rig.cameraCount() == 2 && spurious == 0) {
        EXPECT_GE(expected.size(), 4u) << c.name;
      }
    }
  }
}

TEST(BucketedCandidates, SteadyStateReusesTheScratchAndOutput) {
  const Rig rig = makeSyntheticRig();
  std::mt19937_64 rng(9);
  std::vector<ImagePoint> points_a, points_b;
  simulatedPoints(rig, 0, 1, 4, 100, rng, points_a, points_b);
  StereoScratch scratch;
  std::vector<StereoCandidate> out;
  findStereoCandidates(rig, 0, 1, points_a, points_b, EpipolarOptions{}, scratch, out);
  const std::array<const void*, 6> before{scratch.bucket_start.data(), scratch.bucket_points.data(),
                                          scratch.first_bucket.data(), scratch.bucket_span.data(),
                                          scratch.pixel_jacobian_b.data(), out.data()};
  // The buckets are narrow: each point of b sits in a few of them, not in all (which would be
  // the quadratic loop again).
  const size_t buckets = scratch.bucket_start.size() - 1;
  EXPECT_GE(buckets, 4 * points_b.size() - 1);
  EXPECT_LT(scratch.bucket_points.size(), 4 * points_b.size());
  const std::vector<ImagePoint> fewer_a(points_a.begin(), points_a.begin() + 60);
  for (int k = 0; k < 3; ++k) {
    findStereoCandidates(rig, 0, 1, k == 1 ? std::span<const ImagePoint>(fewer_a) : points_a,
                         points_b, EpipolarOptions{}, scratch, out);
    const std::array<const void*, 6> after{scratch.bucket_start.data(), scratch.bucket_points.data(),
                                           scratch.first_bucket.data(), scratch.bucket_span.data(),
                                           scratch.pixel_jacobian_b.data(), out.data()};
    EXPECT_EQ(after, before);
  }
}

TEST(PriorGatedCandidates, AreExactlyTheCandidatesWithBothBlobsNearAPredictedMarker) {
  std::mt19937_64 rng(10);
  StereoScratch scratch;
  std::vector<ImagePoint> points_a, points_b;
  std::vector<StereoCandidate> all, gated;
  size_t kept_total = 0, dropped_total = 0;
  for (const RigCase& c : rigCases()) {
    simulatedPoints(c.rig, c.a, c.b, 0, 200, rng, points_a, points_b);
    // Predicted markers: world points of some of the candidates, nudged, and one behind camera a.
    referenceCandidates(c.rig, c.a, c.b, points_a, points_b, EpipolarOptions{}, all);
    std::vector<Vec3> predicted;
    for (size_t k = 0; k < all.size(); k += 7) predicted.push_back(all[k].p_world + Vec3(0.002, 0, 0));
    predicted.push_back(c.rig.camera(c.a).T_world_cam * Vec3(0, 0, -1.0));
    const double gate_px = 12.0;
    findStereoCandidatesNearPrior(c.rig, c.a, c.b, points_a, points_b, predicted, gate_px,
                                  EpipolarOptions{}, scratch, gated);
    const auto near = [&](CameraIndex camera, const ImagePoint& point) {
      return std::any_of(predicted.begin(), predicted.end(), [&](const Vec3& p) {
        const std::optional<Vec2> pixel = c.rig.project(camera, p);
        return pixel && (*pixel - point.pixel).norm() <= gate_px;
      });
    };
    std::vector<StereoCandidate> expected;
    for (const StereoCandidate& candidate : all) {
      if (near(c.a, points_a[static_cast<size_t>(candidate.blob_a)]) &&
          near(c.b, points_b[static_cast<size_t>(candidate.blob_b)])) {
        expected.push_back(candidate);
      }
    }
    expectSame(expected, gated, c.name);
    kept_total += expected.size();
    dropped_total += all.size() - expected.size();
  }
  EXPECT_GT(kept_total, 0u);
  EXPECT_GT(dropped_total, 0u);
}

/// The default glove's links and the matcher's tolerance and prior gate (metres): the focus the
/// tracker searches with.
constexpr std::array<double, 3> kLinkLengths{0.044, 0.026, 0.020};
constexpr double kLengthTolerance = 0.0025;
constexpr double kPriorGate = 0.015;

/// Of `all`, those the matcher could place: at a link length (within the tolerance) from another
/// candidate, or within the gate of a predicted marker, judged on their exact points.
std::vector<StereoCandidate> inFocus(const std::vector<StereoCandidate>& all,
                                     std::span<const Vec3> predicted) {
  std::vector<StereoCandidate> kept;
  for (size_t i = 0; i < all.size(); ++i) {
    bool keep = std::any_of(predicted.begin(), predicted.end(), [&](const Vec3& p) {
      return (all[i].p_world - p).norm() <= kPriorGate;
    });
    for (size_t j = 0; j < all.size() && !keep; ++j) {
      const double distance = (all[i].p_world - all[j].p_world).norm();
      for (const double length : kLinkLengths) keep = keep || (j != i && std::abs(distance - length) <= kLengthTolerance);
    }
    if (keep) kept.push_back(all[i]);
  }
  return kept;
}

TEST(FocusedCandidates, KeepEveryCandidateTheMatcherCouldPlaceAndOnlyCandidatesOfTheFullSearch) {
  // Judged on the rays' midpoints, the focus may keep a few more than the exact test (it widens
  // each tolerance by the rays' gap); it must never keep fewer, and what it keeps is the full
  // search's result itself, bit for bit and in order. Bands up to 20 px stretch the gaps far
  // beyond a marker's, so the bound on the exact point's distance from the midpoint is tested.
  std::mt19937_64 rng(11);
  StereoScratch scratch;
  std::vector<ImagePoint> points_a, points_b;
  std::vector<StereoCandidate> all, focused;
  size_t exact_total = 0;
  // The tracker's case: the default band, no prior, 200 blobs per image.
  size_t all_in_clutter = 0, focused_in_clutter = 0;
  for (const RigCase& c : rigCases()) {
    const StereoPairGeometry geometry(c.rig, c.a, c.b);
    for (const double band_px : {2.0, 20.0}) {
      EpipolarOptions options;
      options.band_px = band_px;
      options.max_reprojection_px = band_px;
      for (const int spurious : {0, 20, 50, 200}) {
        for (const bool with_prior : {false, true}) {
          simulatedPoints(c.rig, c.a, c.b, 4, spurious, rng, points_a, points_b);
          findStereoCandidates(geometry, points_a, points_b, options, scratch, all);
          std::vector<Vec3> predicted;
          if (with_prior) {
            for (size_t k = 0; k < all.size(); k += 5) predicted.push_back(all[k].p_world + Vec3(0.004, -0.003, 0.002));
          }
          const CandidateFocus focus{kLinkLengths, kLengthTolerance, predicted, kPriorGate};
          findStereoCandidates(geometry, points_a, points_b, options, focus, scratch, focused);
          // A subsequence of the full result, element for element.
          size_t next = 0;
          for (const StereoCandidate& candidate : focused) {
            while (next < all.size() && (all[next].blob_a != candidate.blob_a || all[next].blob_b != candidate.blob_b)) ++next;
            ASSERT_LT(next, all.size()) << c.name << ": a focused candidate is not in the full result";
            expectSame({all[next]}, {candidate}, c.name);
            ++next;
          }
          // Containing every candidate in focus by the exact test.
          const std::vector<StereoCandidate> exact = inFocus(all, predicted);
          for (const StereoCandidate& wanted : exact) {
            EXPECT_TRUE(std::any_of(focused.begin(), focused.end(), [&](const StereoCandidate& k) {
              return k.blob_a == wanted.blob_a && k.blob_b == wanted.blob_b;
            })) << c.name << " band " << band_px << " px, " << spurious << " spurious: blobs " << wanted.blob_a << ", "
                << wanted.blob_b << " dropped";
          }
          exact_total += exact.size();
          if (band_px == EpipolarOptions{}.band_px && !with_prior && spurious == 200) {
            all_in_clutter += all.size();
            focused_in_clutter += focused.size();
          }
        }
      }
    }
  }
  EXPECT_GT(exact_total, 100u);  // not vacuous
  // And in clutter it drops most pairings: what makes it worth having.
  EXPECT_LT(focused_in_clutter, all_in_clutter / 2) << "all " << all_in_clutter << ", focused " << focused_in_clutter;
}

}  // namespace
}  // namespace fingertrack
