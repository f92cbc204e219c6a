#include "fingertrack/camera/camera_model.hpp"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/calib3d.hpp>

namespace fingertrack {
namespace {

CameraIntrinsics distortedIntrinsics() {
  CameraIntrinsics in;
  in.distortion = {-0.21, 0.08, 0.0012, -0.0009, -0.015};
  in.cx_px = 650.3;
  in.cy_px = 498.7;
  in.fy_px = 1111.0;
  return in;
}

TEST(CameraModel, ProjectionMatchesOpenCv) {
  const CameraModel camera(distortedIntrinsics());
  const auto& in = camera.intrinsics();
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> lateral(-0.4, 0.4), depth(0.5, 2.0);
  std::vector<cv::Point3d> points;
  for (int i = 0; i < 200; ++i) points.emplace_back(lateral(rng), lateral(rng), depth(rng));
  cv::Mat k = (cv::Mat_<double>(3, 3) << in.fx_px, 0, in.cx_px, 0, in.fy_px, in.cy_px, 0, 0, 1);
  cv::Mat d(1, 5, CV_64F, const_cast<double*>(in.distortion.data()));
  std::vector<cv::Point2d> expected;
  cv::projectPoints(points, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k, d, expected);
  for (size_t i = 0; i < points.size(); ++i) {
    const auto pixel = camera.project(Vec3(points[i].x, points[i].y, points[i].z));
    ASSERT_TRUE(pixel);
    EXPECT_NEAR(pixel->x(), expected[i].x, 1e-9);
    EXPECT_NEAR(pixel->y(), expected[i].y, 1e-9);
  }
}

TEST(CameraModel, ProjectionJacobianMatchesNumericDifferences) {
  const CameraModel camera(distortedIntrinsics());
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> lateral(-0.4, 0.4), depth(0.5, 2.0);
  for (int trial = 0; trial < 100; ++trial) {
    const Vec3 p(lateral(rng), lateral(rng), depth(rng));
    Mat23 analytic;
    ASSERT_TRUE(camera.project(p, &analytic));
    Mat23 numeric;
    constexpr double h = 1e-6;
    for (int axis = 0; axis < 3; ++axis) {
      Vec3 plus = p, minus = p;
      plus[axis] += h;
      minus[axis] -= h;
      numeric.col(axis) = (*camera.project(plus) - *camera.project(minus)) / (2 * h);
    }
    EXPECT_LT((analytic - numeric).cwiseAbs().maxCoeff(), 1e-4 * analytic.cwiseAbs().maxCoeff());
  }
}

TEST(CameraModel, UndistortInvertsDistortAcrossTheImage) {
  const CameraModel camera(distortedIntrinsics());
  for (int v = 0; v < camera.height(); v += 64) {
    for (int u = 0; u < camera.width(); u += 64) {
      const Vec2 pixel(u, v);
      const Vec2 back = camera.normalizedToPixel(camera.pixelToNormalized(pixel));
      EXPECT_LT((back - pixel).norm(), 1e-9) << "at " << u << "," << v;
    }
  }
}

TEST(CameraModel, PointsBehindTheCameraDoNotProject) {
  const CameraModel camera(distortedIntrinsics());
  EXPECT_FALSE(camera.project(Vec3(0, 0, -1)));
  EXPECT_FALSE(camera.project(Vec3(0.1, 0, 0)));
}

TEST(CameraIntrinsics, ValidateNamesTheBrokenField) {
  CameraIntrinsics in;
  in.fx_px = -3;
  in.cx_px = 5000;
  const Violations v = in.validate();
  ASSERT_EQ(v.size(), 2u);
  EXPECT_EQ(v[0].key, "fx");
  EXPECT_EQ(v[1].key, "cx");
  EXPECT_EQ(v[1].rule, "principal point must lie inside the image");
}

}  // namespace
}  // namespace fingertrack
