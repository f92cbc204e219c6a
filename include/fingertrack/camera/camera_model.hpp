#pragma once
// Pinhole camera with OpenCV's five-coefficient distortion model (k1, k2, p1, p2, k3).
// Pixel coordinates: origin at the centre of the top-left pixel, u to the right, v down.
// Camera frame: x right, y down, z forward (OpenCV).
#include <array>
#include <optional>

#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack {

struct CameraIntrinsics {
  int width_px = 1280;
  int height_px = 1024;
  double fx_px = 1108.5;
  double fy_px = 1108.5;
  double cx_px = 639.5;
  double cy_px = 511.5;
  /// k1, k2, p1, p2, k3 as in OpenCV.
  std::array<double, 5> distortion{0, 0, 0, 0, 0};

  Violations validate() const;
  Mat3 K() const;
};

/// The distortion of a normalised point (x, y) with its Jacobian d distorted / d normalised,
/// written once for one point (Real = double) and for lanes of points (a GCC vector of doubles):
/// the same operations in the same order, so that both give the same bits.
template <class Real>
struct DistortionAt {
  Real x, y;
  Real d_x_d_x, d_x_d_y, d_y_d_x, d_y_d_y;
};

template <class Real>
[[gnu::always_inline]] inline DistortionAt<Real> distortionAt(
    const std::array<double, 5>& coefficients, Real x, Real y) {
  const auto& [k1, k2, p1, p2, k3] = coefficients;
  const Real r2 = x * x + y * y;
  const Real radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  // d radial / d r2, so that d radial / dx = 2x · dradial.
  const Real dradial = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2);
  const Real cross = 2.0 * x * y * dradial + 2.0 * p1 * x + 2.0 * p2 * y;
  return {x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x),
          y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y,
          radial + 2.0 * x * x * dradial + 2.0 * p1 * y + 6.0 * p2 * x,
          cross,
          cross,
          radial + 2.0 * y * y * dradial + 6.0 * p1 * y + 2.0 * p2 * x};
}

class CameraModel {
 public:
  CameraModel() = default;
  explicit CameraModel(const CameraIntrinsics& intrinsics) : in_(intrinsics) {}

  const CameraIntrinsics& intrinsics() const { return in_; }
  int width() const { return in_.width_px; }
  int height() const { return in_.height_px; }

  /// Normalised image point (x/z, y/z) → distorted normalised point, with its 2×2 Jacobian.
  Vec2 distort(const Vec2& normalized, Mat2* d_distorted_d_normalized = nullptr) const;
  /// Inverse of distort() by Gauss-Newton; accurate to 1e-12 inside the image.
  Vec2 undistort(const Vec2& distorted_normalized) const;

  /// Point in the camera frame → pixel. Returns nullopt behind the camera (z ≤ 1 mm).
  /// The optional Jacobian is d pixel / d p_cam.
  std::optional<Vec2> project(const Vec3& p_cam, Mat23* d_pixel_d_point = nullptr) const;
  /// Pixel (distorted) → normalised undistorted image point (x/z, y/z).
  Vec2 pixelToNormalized(const Vec2& pixel) const;
  /// Normalised undistorted point → pixel (distorted).
  Vec2 normalizedToPixel(const Vec2& normalized) const;
  /// Unit ray in the camera frame through a (distorted) pixel.
  Vec3 bearing(const Vec2& pixel) const;
  bool inImage(const Vec2& pixel, double margin_px = 0.0) const;

 private:
  CameraIntrinsics in_;
};

}  // namespace fingertrack
