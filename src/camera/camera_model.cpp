#include "fingertrack/camera/camera_model.hpp"

#include <cmath>

#include <Eigen/LU>

namespace fingertrack {

Violations CameraIntrinsics::validate() const {
  Checks checks;
  checks.inRange("image_width", width_px, 1, 16384).inRange("image_height", height_px, 1, 16384);
  checks.positive("fx", fx_px).positive("fy", fy_px);
  checks.require(std::isfinite(cx_px) && cx_px >= -0.5 && cx_px <= width_px - 0.5, "cx",
                 formatValue(cx_px), "principal point must lie inside the image");
  checks.require(std::isfinite(cy_px) && cy_px >= -0.5 && cy_px <= height_px - 0.5, "cy",
                 formatValue(cy_px), "principal point must lie inside the image");
  static constexpr const char* kNames[5] = {"k1", "k2", "p1", "p2", "k3"};
  for (size_t i = 0; i < distortion.size(); ++i) checks.finite(kNames[i], distortion[i]);
  return checks.take();
}

Mat3 CameraIntrinsics::K() const {
  Mat3 k;
  k << fx_px, 0, cx_px, 0, fy_px, cy_px, 0, 0, 1;
  return k;
}

Vec2 CameraModel::distort(const Vec2& n, Mat2* jacobian) const {
  const DistortionAt<double> d = distortionAt(in_.distortion, n.x(), n.y());
  if (jacobian) *jacobian << d.d_x_d_x, d.d_x_d_y, d.d_y_d_x, d.d_y_d_y;
  return Vec2(d.x, d.y);
}

Vec2 CameraModel::undistort(const Vec2& distorted) const {
  Vec2 n = distorted;
  for (int iteration = 0; iteration < 30; ++iteration) {
    Mat2 jacobian;
    const Vec2 residual = distort(n, &jacobian) - distorted;
    const double det = jacobian.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-12) break;
    const Vec2 step = jacobian.inverse() * residual;
    n -= step;
    if (step.squaredNorm() < 1e-28) break;
  }
  return n;
}

std::optional<Vec2> CameraModel::project(const Vec3& p, Mat23* jacobian) const {
  constexpr double kMinDepth = 1e-3;
  if (!(p.z() > kMinDepth)) return std::nullopt;
  const double inv_z = 1.0 / p.z();
  const Vec2 n(p.x() * inv_z, p.y() * inv_z);
  Mat2 d_distorted;
  const Vec2 d = distort(n, jacobian ? &d_distorted : nullptr);
  if (jacobian) {
    Mat23 d_normalized;
    d_normalized << inv_z, 0, -n.x() * inv_z, 0, inv_z, -n.y() * inv_z;
    const Eigen::DiagonalMatrix<double, 2> d_pixel(in_.fx_px, in_.fy_px);
    *jacobian = d_pixel * d_distorted * d_normalized;
  }
  return Vec2(in_.fx_px * d.x() + in_.cx_px, in_.fy_px * d.y() + in_.cy_px);
}

Vec2 CameraModel::pixelToNormalized(const Vec2& pixel) const {
  return undistort(Vec2((pixel.x() - in_.cx_px) / in_.fx_px, (pixel.y() - in_.cy_px) / in_.fy_px));
}

Vec2 CameraModel::normalizedToPixel(const Vec2& normalized) const {
  const Vec2 d = distort(normalized);
  return Vec2(in_.fx_px * d.x() + in_.cx_px, in_.fy_px * d.y() + in_.cy_px);
}

Vec3 CameraModel::bearing(const Vec2& pixel) const {
  const Vec2 n = pixelToNormalized(pixel);
  return Vec3(n.x(), n.y(), 1.0).normalized();
}

bool CameraModel::inImage(const Vec2& pixel, double margin_px) const {
  return pixel.x() >= -0.5 + margin_px && pixel.y() >= -0.5 + margin_px &&
         pixel.x() <= in_.width_px - 0.5 - margin_px && pixel.y() <= in_.height_px - 0.5 - margin_px;
}

}  // namespace fingertrack
