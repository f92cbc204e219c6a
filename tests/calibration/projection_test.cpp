#include "fingertrack/calibration/projection.hpp"

#include <random>

#include <gtest/gtest.h>

#include "fingertrack/camera/camera_model.hpp"

namespace fingertrack::calibration {
namespace {

TEST(Projection, TemplatedRadialProjectionAgreesWithCameraModel) {
  CameraIntrinsics in;
  in.fx_px = in.fy_px = 1108.5;
  in.cx_px = 643.0;
  in.cy_px = 509.0;
  in.distortion = {-0.08, 0.03, 0.0, 0.0, 0.0};
  const CameraModel model(in);
  const double principal[2] = {in.cx_px, in.cy_px};
  const double radial[2] = {in.distortion[0], in.distortion[1]};
  std::mt19937_64 random(3);
  std::uniform_real_distribution<double> lateral(-0.6, 0.6), depth(0.2, 3.0);
  for (int i = 0; i < 1000; ++i) {
    const Vec3 p(lateral(random), lateral(random), depth(random));
    const auto expected = model.project(p * p.z());
    ASSERT_TRUE(expected);
    const Vec3 p_cam = p * p.z();
    Vec2 pixel;
    projectRadial(in.fx_px, principal, radial, p_cam.data(), pixel.data());
    EXPECT_LT((pixel - *expected).norm(), 1e-9) << p_cam.transpose();
  }
}

}  // namespace
}  // namespace fingertrack::calibration
