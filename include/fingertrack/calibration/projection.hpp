#pragma once
// The camera model's projection written once more as a template, because Ceres differentiates
// it with Jets. Only the unknowns the self-calibration solves for appear (one focal length, the
// principal point, radial k1 and k2); tests check it against CameraModel::project to 1e-9 px.
namespace fingertrack::calibration {

/// p_cam (3) → distorted pixel (2) with pixel = f · distort(x/z, y/z) + c, radial = 1 + k1 r² + k2 r⁴.
template <typename T>
void projectRadial(const T& focal_px, const T* principal_px, const T* radial, const T* p_cam,
                   T* pixel) {
  const T x = p_cam[0] / p_cam[2];
  const T y = p_cam[1] / p_cam[2];
  const T r2 = x * x + y * y;
  const T scale = T(1.0) + r2 * (radial[0] + r2 * radial[1]);
  pixel[0] = focal_px * x * scale + principal_px[0];
  pixel[1] = focal_px * y * scale + principal_px[1];
}

}  // namespace fingertrack::calibration
