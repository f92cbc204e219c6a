#include "fingertrack/stereo/epipolar.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "synthetic_rig.hpp"

namespace fingertrack {
namespace {

using testing::makeSyntheticRig;
using testing::RigCase;
using testing::rigCases;
using testing::SyntheticRigSpec;
using testing::uniformInBox;
using testing::visibleInAll;

const Vec3 kWorkspaceHalfExtent(0.2, 0.2, 0.15);

/// Image point of a world point in camera `camera`, as undistortPoints would produce it.
ImagePoint observe(const Rig& rig, CameraIndex camera, const Vec3& p_world,
                   const Vec2& pixel_noise = Vec2::Zero()) {
  const Vec2 pixel = *rig.project(camera, p_world) + pixel_noise;
  return {pixel, rig.camera(camera).model.pixelToNormalized(pixel)};
}

/// Image point of a ray given by its normalised coordinates (also for points behind the camera,
/// whose x/z, y/z are those of the ray through the camera centre).
ImagePoint fromNormalized(const Rig& rig, CameraIndex camera, const Vec3& p_world) {
  const Vec3 p_cam = rig.camera(camera).T_world_cam.inverse() * p_world;
  const Vec2 normalized = p_cam.head<2>() / p_cam.z();
  return {rig.camera(camera).model.normalizedToPixel(normalized), normalized};
}

Rig threeCameraRig() {
  SyntheticRigSpec spec;
  spec.camera_count = 3;
  spec.separation_deg = 60.0;
  return makeSyntheticRig(spec);
}

Vec3 randomVisiblePoint(const Rig& rig, std::mt19937_64& rng) {
  for (;;) {
    const Vec3 p = uniformInBox(rng, kWorkspaceHalfExtent);
    if (visibleInAll(rig, p, 5.0)) return p;
  }
}

TEST(EpipolarOptions, DefaultsAreValidAndBadValuesAreNamed) {
  EXPECT_TRUE(EpipolarOptions{}.validate().empty());
  EpipolarOptions options;
  options.band_px = -1.0;
  options.max_depth = 0.01;
  const Violations violations = options.validate();
  ASSERT_EQ(violations.size(), 2u);
  EXPECT_EQ(violations[0].key, "band_px");
  EXPECT_EQ(violations[1].key, "max_depth");
}

TEST(Triangulate, NoiseFreePointsAreExact) {
  std::mt19937_64 rng(11);
  for (const double separation_deg : {60.0, 75.0, 90.0}) {
    SyntheticRigSpec spec;
    spec.separation_deg = separation_deg;
    const Rig rig = makeSyntheticRig(spec);
    for (int trial = 0; trial < 300; ++trial) {
      const Vec3 truth = randomVisiblePoint(rig, rng);
      const std::array<TriangulationInput, 2> observations{
          TriangulationInput{0, observe(rig, 0, truth)},
          TriangulationInput{1, observe(rig, 1, truth)}};
      double rms_px = -1.0;
      const std::optional<Vec3> p = triangulate(rig, observations, &rms_px);
      ASSERT_TRUE(p);
      EXPECT_LT((*p - truth).norm(), 1e-9) << "separation " << separation_deg;
      EXPECT_LT(rms_px, 1e-6);
      EXPECT_GE(rms_px, 0.0);
    }
  }
}

TEST(Triangulate, PixelNoiseErrorMatchesFirstOrderPrediction) {
  // With isotropic pixel noise σ the refined point is the maximum-likelihood estimate, so to
  // first order its covariance is σ²(JᵀJ)⁻¹ with J the stacked d pixel / d world Jacobians.
  const Rig rig = makeSyntheticRig();
  std::mt19937_64 rng(12);
  const double sigma_px = 0.1;
  std::normal_distribution<double> noise(0.0, sigma_px);
  double squared_error_sum = 0.0;
  double predicted_sum = 0.0;
  double rms_px_sum = 0.0;
  const int trials = 4000;
  for (int trial = 0; trial < trials; ++trial) {
    const Vec3 truth = randomVisiblePoint(rig, rng);
    Mat3 information = Mat3::Zero();
    std::array<TriangulationInput, 2> observations;
    for (int camera = 0; camera < 2; ++camera) {
      Mat23 jacobian;
      ASSERT_TRUE(rig.project(camera, truth, &jacobian));
      information += jacobian.transpose() * jacobian;
      observations[static_cast<size_t>(camera)] = {
          camera, observe(rig, camera, truth, Vec2(noise(rng), noise(rng)))};
    }
    double rms_px = 0.0;
    const std::optional<Vec3> p = triangulate(rig, observations, &rms_px);
    ASSERT_TRUE(p);
    squared_error_sum += (*p - truth).squaredNorm();
    predicted_sum += sigma_px * sigma_px * information.inverse().trace();
    rms_px_sum += rms_px;
  }
  const double measured_rms = std::sqrt(squared_error_sum / trials);
  const double predicted_rms = std::sqrt(predicted_sum / trials);
  std::cout << "3-D RMS error at 0.1 px: measured " << measured_rms * 1e3 << " mm, predicted "
            << predicted_rms * 1e3 << " mm, mean reprojection RMS " << rms_px_sum / trials
            << " px\n";
  // 4000 trials: the mean squared error is within a few percent of its expectation.
  EXPECT_NEAR(measured_rms / predicted_rms, 1.0, 0.06);
  // Two views leave one residual degree of freedom of the four pixel coordinates: the
  // expected RMS over two observations is σ·sqrt(1/2)·E|N(0,1)| ≈ 0.056 px for σ = 0.1 px.
  EXPECT_NEAR(rms_px_sum / trials, sigma_px * std::sqrt(0.5) * std::sqrt(2.0 / kPi), 0.005);
}

TEST(Triangulate, ThreeCamerasAreExactAndTheRmsCoversAllViews) {
  const Rig rig = threeCameraRig();
  std::mt19937_64 rng(13);
  for (int trial = 0; trial < 100; ++trial) {
    const Vec3 truth = randomVisiblePoint(rig, rng);
    std::array<TriangulationInput, 3> observations;
    for (int camera = 0; camera < 3; ++camera) {
      observations[static_cast<size_t>(camera)] = {camera, observe(rig, camera, truth)};
    }
    const std::optional<Vec3> p = triangulate(rig, observations);
    ASSERT_TRUE(p);
    EXPECT_LT((*p - truth).norm(), 1e-9);
  }
  // A 3 px error in one of three views: the refined point spreads it, the RMS reports it.
  const Vec3 truth(0.02, -0.03, 0.05);
  std::array<TriangulationInput, 3> observations;
  for (int camera = 0; camera < 3; ++camera) {
    observations[static_cast<size_t>(camera)] = {
        camera, observe(rig, camera, truth, camera == 2 ? Vec2(3.0, 0.0) : Vec2::Zero())};
  }
  double rms_px = 0.0;
  ASSERT_TRUE(triangulate(rig, observations, &rms_px));
  EXPECT_GT(rms_px, 0.5);
  EXPECT_LT(rms_px, 3.0);
}

TEST(Triangulate, DegenerateGeometryIsRejectedWithoutNaN) {
  const Rig rig = makeSyntheticRig();
  const ImagePoint point = observe(rig, 0, Vec3(0.01, 0.02, 0.03));
  // The same ray twice: the depth is unobservable.
  const std::array<TriangulationInput, 2> same_ray{TriangulationInput{0, point},
                                                   TriangulationInput{0, point}};
  EXPECT_FALSE(triangulate(rig, same_ray));
  const std::array<TriangulationInput, 1> single{TriangulationInput{0, point}};
  EXPECT_FALSE(triangulate(rig, single));
  ImagePoint not_a_number = point;
  not_a_number.normalized.x() = std::nan("");
  const std::array<TriangulationInput, 2> with_nan{TriangulationInput{0, point},
                                                   TriangulationInput{1, not_a_number}};
  EXPECT_FALSE(triangulate(rig, with_nan));
  const std::array<TriangulationInput, 2> bad_camera{TriangulationInput{0, point},
                                                     TriangulationInput{7, point}};
  EXPECT_FALSE(triangulate(rig, bad_camera));
}

TEST(TriangulateTwoView, NoiseFreePointsAreExact) {
  std::mt19937_64 rng(21);
  for (const RigCase& c : rigCases()) {
    const StereoPairGeometry pair(c.rig, c.a, c.b);
    ASSERT_TRUE(pair.valid) << c.name;
    for (int trial = 0; trial < 300; ++trial) {
      const Vec3 truth = randomVisiblePoint(c.rig, rng);
      double rms_px = -1.0;
      const std::optional<Vec3> p =
          triangulateTwoView(pair, observe(c.rig, c.a, truth), observe(c.rig, c.b, truth), &rms_px);
      ASSERT_TRUE(p) << c.name;
      EXPECT_LT((*p - truth).norm(), 1e-9) << c.name;
      EXPECT_LT(rms_px, 1e-6) << c.name;
      EXPECT_GE(rms_px, 0.0) << c.name;
    }
  }
}

TEST(TriangulateTwoView, WithPixelNoiseItIsTheMaximumLikelihoodPointOfTriangulate) {
  // The closed-form midpoint alone is not the maximum-likelihood point (it weighs the cameras
  // by depth, not by pixels); after the refinement it must be triangulate()'s, so the
  // accuracy of the candidates is unchanged. Noise from well below to far above a blob
  // centroid's, up to what still fits the 2 px band.
  std::mt19937_64 rng(22);
  for (const RigCase& c : rigCases()) {
    const StereoPairGeometry pair(c.rig, c.a, c.b);
    for (const double sigma_px : {0.1, 0.3, 1.0}) {
      std::normal_distribution<double> noise(0.0, sigma_px);
      double largest_difference = 0.0;
      double largest_rms_difference = 0.0;
      double squared_error_two_view = 0.0;
      double squared_error_reference = 0.0;
      const int trials = 500;
      for (int trial = 0; trial < trials; ++trial) {
        const Vec3 truth = randomVisiblePoint(c.rig, rng);
        const ImagePoint point_a = observe(c.rig, c.a, truth, Vec2(noise(rng), noise(rng)));
        const ImagePoint point_b = observe(c.rig, c.b, truth, Vec2(noise(rng), noise(rng)));
        const std::array<TriangulationInput, 2> observations{TriangulationInput{c.a, point_a},
                                                             TriangulationInput{c.b, point_b}};
        double rms_reference = 0.0;
        double rms_two_view = 0.0;
        const std::optional<Vec3> reference = triangulate(c.rig, observations, &rms_reference);
        const std::optional<Vec3> two_view =
            triangulateTwoView(pair, point_a, point_b, &rms_two_view);
        ASSERT_TRUE(reference);
        ASSERT_TRUE(two_view) << c.name << " σ " << sigma_px;
        largest_difference = std::max(largest_difference, (*two_view - *reference).norm());
        largest_rms_difference =
            std::max(largest_rms_difference, std::abs(rms_two_view - rms_reference));
        squared_error_two_view += (*two_view - truth).squaredNorm();
        squared_error_reference += (*reference - truth).squaredNorm();
      }
      // The triangulation error itself is 0.1–1 mm: 10⁻⁸ m is four orders below it (two
      // steps measured ≤ 3·10⁻⁹ m at σ = 1 px; one step would leave 2·10⁻⁶ m).
      EXPECT_LT(largest_difference, 1e-8) << c.name << " σ " << sigma_px;
      EXPECT_LT(largest_rms_difference, 1e-6) << c.name << " σ " << sigma_px;
      EXPECT_NEAR(std::sqrt(squared_error_two_view / squared_error_reference), 1.0, 1e-6)
          << c.name << " σ " << sigma_px;
    }
  }
}

TEST(TriangulateTwoView, DegenerateGeometryIsRejectedWithoutNaN) {
  const Rig rig = makeSyntheticRig();
  const StereoPairGeometry pair(rig, 0, 1);
  const Vec3 truth(0.01, 0.02, 0.03);
  const ImagePoint point_a = observe(rig, 0, truth);
  const ImagePoint point_b = observe(rig, 1, truth);
  EXPECT_TRUE(triangulateTwoView(pair, point_a, point_b));
  // Not a pair of distinct cameras of the rig.
  EXPECT_FALSE(StereoPairGeometry(rig, 0, 0).valid);
  EXPECT_FALSE(StereoPairGeometry(rig, 0, 2).valid);
  EXPECT_FALSE(StereoPairGeometry(rig, -1, 1).valid);
  EXPECT_FALSE(triangulateTwoView(StereoPairGeometry(rig, 0, 0), point_a, point_a));
  EXPECT_FALSE(triangulateTwoView(StereoPairGeometry{}, point_a, point_b));
  // Rays meeting behind camera a (the ray of a through a point behind it) or behind b.
  const Vec3 behind_a = rig.camera(0).T_world_cam * Vec3(0.05, 0.02, -0.5);
  EXPECT_FALSE(triangulateTwoView(pair, fromNormalized(rig, 0, behind_a), observe(rig, 1, behind_a)));
  const Vec3 behind_b = rig.camera(1).T_world_cam * Vec3(-0.03, 0.01, -0.4);
  EXPECT_FALSE(triangulateTwoView(pair, observe(rig, 0, behind_b), fromNormalized(rig, 1, behind_b)));
  // Parallel rays: both cameras looking along the baseline's perpendicular at infinity.
  const Vec3 far_away = 1e9 * Vec3(0.0, 0.0, -1.0);
  EXPECT_FALSE(triangulateTwoView(pair, fromNormalized(rig, 0, far_away), fromNormalized(rig, 1, far_away)));
  ImagePoint not_a_number = point_b;
  not_a_number.normalized.y() = std::nan("");
  EXPECT_FALSE(triangulateTwoView(pair, point_a, not_a_number));
  not_a_number = point_a;
  not_a_number.pixel.x() = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(triangulateTwoView(pair, not_a_number, point_b));
}

TEST(EpipolarDistance, MeasuresPixelsNormalToTheDistortedEpipolarCurve) {
  const Rig rig = makeSyntheticRig();
  const Mat3 essential = rig.essential(0, 1);
  const CameraModel& camera_b = rig.camera(1).model;
  std::mt19937_64 rng(14);
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 truth = randomVisiblePoint(rig, rng);
    const ImagePoint point_a = observe(rig, 0, truth);
    const Vec3 centre_a = rig.camera(0).T_world_cam.translation();
    const Vec3 along_ray = (truth - centre_a).normalized();
    // Tangent of the epipolar curve in b: the image of the ray of a near the point.
    const Vec2 tangent =
        (*rig.project(1, truth + 1e-4 * along_ray) - *rig.project(1, truth - 1e-4 * along_ray))
            .normalized();
    const Vec2 normal(-tangent.y(), tangent.x());
    for (const double offset_px : {0.0, 0.7, -1.5, 3.0}) {
      const Vec2 pixel = *rig.project(1, truth) + offset_px * normal;
      const ImagePoint point_b{pixel, camera_b.pixelToNormalized(pixel)};
      const std::optional<double> distance = epipolarDistancePx(camera_b, essential, point_a, point_b);
      ASSERT_TRUE(distance);
      EXPECT_NEAR(*distance, std::abs(offset_px), 2e-3);
    }
  }
}

/// Offset of `offset_px` normal to the epipolar curve of `truth`'s image in a, at its image in b.
Vec2 offsetFromEpipolarCurve(const Rig& rig, const Vec3& truth, double offset_px) {
  const Vec3 along_ray = (truth - rig.camera(0).T_world_cam.translation()).normalized();
  const Vec2 tangent =
      (*rig.project(1, truth + 1e-4 * along_ray) - *rig.project(1, truth - 1e-4 * along_ray))
          .normalized();
  return *rig.project(1, truth) + offset_px * Vec2(-tangent.y(), tangent.x());
}

TEST(FindStereoCandidates, EveryBlobInsideTheBandIsACandidateAndNoneOutside) {
  const Rig rig = makeSyntheticRig();
  const CameraModel& camera_b = rig.camera(1).model;
  const EpipolarOptions options;
  std::mt19937_64 rng(15);
  int tested = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Vec3 near_point = randomVisiblePoint(rig, rng);
    // A second point on the same ray of camera a, 12 cm farther: same blob in a, another blob
    // on the same epipolar line in b.
    const Vec3 centre_a = rig.camera(0).T_world_cam.translation();
    const Vec3 far_point = near_point + 0.12 * (near_point - centre_a).normalized();
    if (!visibleInAll(rig, far_point, 5.0)) continue;
    ++tested;
    const std::vector<ImagePoint> points_a{observe(rig, 0, near_point)};
    const std::array<Vec2, 4> pixels_b{
        offsetFromEpipolarCurve(rig, near_point, options.band_px + 0.5),  // outside
        *rig.project(1, far_point),
        offsetFromEpipolarCurve(rig, near_point, -(options.band_px - 0.3)),  // inside
        *rig.project(1, near_point)};
    std::vector<ImagePoint> points_b;
    undistortPoints(camera_b, pixels_b, points_b);
    std::vector<StereoCandidate> candidates;
    findStereoCandidates(rig, 0, 1, points_a, points_b, options, candidates);

    std::vector<int> blobs_b;
    for (const StereoCandidate& candidate : candidates) {
      EXPECT_EQ(candidate.camera_a, 0);
      EXPECT_EQ(candidate.camera_b, 1);
      EXPECT_EQ(candidate.blob_a, 0);
      blobs_b.push_back(candidate.blob_b);
      if (candidate.blob_b == 1) {
        EXPECT_LT((candidate.p_world - far_point).norm(), 1e-9);
      }
      if (candidate.blob_b == 3) {
        EXPECT_LT((candidate.p_world - near_point).norm(), 1e-9);
      }
      if (candidate.blob_b == 2) {
        EXPECT_NEAR(candidate.epipolar_distance_px, options.band_px - 0.3, 5e-3);
        // The 1.7 px mismatch is shared by the two views.
        EXPECT_GT(candidate.reprojection_rms_px, 0.3);
        EXPECT_LT(candidate.reprojection_rms_px, 1.7);
      }
    }
    std::sort(blobs_b.begin(), blobs_b.end());
    EXPECT_EQ(blobs_b, (std::vector<int>{1, 2, 3}));
  }
  EXPECT_GT(tested, 150);
}

TEST(FindStereoCandidates, PairsBehindACameraOrOutsideTheDepthRangeAreDropped) {
  const Rig rig = makeSyntheticRig();
  const Vec3 centre_a = rig.camera(0).T_world_cam.translation();
  const Vec3 axis_a = rig.camera(0).T_world_cam.linear().col(2);
  // 30 cm behind camera a and off its axis: its rays still meet, at negative depth in a.
  const Vec3 behind = centre_a - 0.3 * axis_a + 0.05 * rig.camera(0).T_world_cam.linear().col(0);
  const Vec3 in_front(0.03, -0.02, 0.04);
  const EpipolarOptions options;
  std::vector<StereoCandidate> candidates;
  for (const bool use_behind : {true, false}) {
    const Vec3& p = use_behind ? behind : in_front;
    const std::vector<ImagePoint> points_a{fromNormalized(rig, 0, p)};
    const std::vector<ImagePoint> points_b{fromNormalized(rig, 1, p)};
    ASSERT_LT(*epipolarDistancePx(rig.camera(1).model, rig.essential(0, 1), points_a[0],
                                  points_b[0]),
              1e-6);
    findStereoCandidates(rig, 0, 1, points_a, points_b, options, candidates);
    EXPECT_EQ(candidates.size(), use_behind ? 0u : 1u);
    const std::array<TriangulationInput, 2> observations{TriangulationInput{0, points_a[0]},
                                                         TriangulationInput{1, points_b[0]}};
    EXPECT_EQ(triangulate(rig, observations).has_value(), !use_behind);
  }

  const std::vector<ImagePoint> points_a{observe(rig, 0, in_front)};
  const std::vector<ImagePoint> points_b{observe(rig, 1, in_front)};
  const double depth_a = (rig.camera(0).T_world_cam.inverse() * in_front).z();
  EpipolarOptions near_only;
  near_only.max_depth = depth_a - 0.01;
  findStereoCandidates(rig, 0, 1, points_a, points_b, near_only, candidates);
  EXPECT_TRUE(candidates.empty());
  EpipolarOptions far_only;
  far_only.min_depth = depth_a + 0.01;
  far_only.max_depth = depth_a + 1.0;
  findStereoCandidates(rig, 0, 1, points_a, points_b, far_only, candidates);
  EXPECT_TRUE(candidates.empty());
}

TEST(FindStereoCandidates, ReprojectionLimitDropsPairsThatOnlyJustFitTheBand) {
  const Rig rig = makeSyntheticRig();
  const Vec3 truth(-0.04, 0.05, 0.02);
  const std::vector<ImagePoint> points_a{observe(rig, 0, truth)};
  std::vector<ImagePoint> points_b;
  const std::array<Vec2, 1> pixels_b{offsetFromEpipolarCurve(rig, truth, 1.8)};
  undistortPoints(rig.camera(1).model, pixels_b, points_b);
  EpipolarOptions options;
  std::vector<StereoCandidate> candidates;
  findStereoCandidates(rig, 0, 1, points_a, points_b, options, candidates);
  ASSERT_EQ(candidates.size(), 1u);
  options.max_reprojection_px = 0.5 * candidates[0].reprojection_rms_px;
  findStereoCandidates(rig, 0, 1, points_a, points_b, options, candidates);
  EXPECT_TRUE(candidates.empty());
}

TEST(FindStereoCandidates, WorksForAnyPairOfCamerasAndReusesTheOutputVector) {
  const Rig rig = threeCameraRig();
  std::mt19937_64 rng(16);
  std::vector<Vec3> truths;
  for (int i = 0; i < 6; ++i) truths.push_back(randomVisiblePoint(rig, rng));
  std::array<std::vector<ImagePoint>, 3> points;
  for (int camera = 0; camera < 3; ++camera) {
    std::vector<Vec2> pixels;
    // Reverse order in camera 0 so that blob indices differ between cameras.
    for (size_t i = 0; i < truths.size(); ++i) {
      pixels.push_back(*rig.project(camera, truths[camera == 0 ? truths.size() - 1 - i : i]));
    }
    undistortPoints(rig.camera(camera).model, pixels, points[static_cast<size_t>(camera)]);
  }
  std::vector<StereoCandidate> candidates;
  findStereoCandidates(rig, 2, 0, points[2], points[0], EpipolarOptions{}, candidates);
  int true_pairs = 0;
  for (const StereoCandidate& candidate : candidates) {
    EXPECT_EQ(candidate.camera_a, 2);
    EXPECT_EQ(candidate.camera_b, 0);
    if (candidate.blob_b == static_cast<int>(truths.size()) - 1 - candidate.blob_a) {
      ++true_pairs;
      EXPECT_LT((candidate.p_world - truths[static_cast<size_t>(candidate.blob_a)]).norm(), 1e-9);
    }
  }
  EXPECT_EQ(true_pairs, static_cast<int>(truths.size()));

  const StereoCandidate* storage = candidates.data();
  const size_t capacity = candidates.capacity();
  findStereoCandidates(rig, 2, 0, points[2], points[0], EpipolarOptions{}, candidates);
  EXPECT_EQ(candidates.data(), storage);
  EXPECT_EQ(candidates.capacity(), capacity);
  // Nonsense camera indices give no candidates, not an exception.
  findStereoCandidates(rig, 0, 0, points[0], points[0], EpipolarOptions{}, candidates);
  EXPECT_TRUE(candidates.empty());
  findStereoCandidates(rig, 0, 5, points[0], points[1], EpipolarOptions{}, candidates);
  EXPECT_TRUE(candidates.empty());
}

}  // namespace
}  // namespace fingertrack
