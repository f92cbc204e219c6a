#pragma once
// A rig is a list of calibrated cameras placed in the world (table) frame. Cameras are indices,
// so a third camera is a longer list, not a new field.
#include <string>
#include <vector>

#include "fingertrack/camera/camera_model.hpp"

namespace fingertrack {

struct RigCamera {
  CameraModel model;
  /// p_world = T_world_cam * p_cam.
  Pose3 T_world_cam = Pose3::Identity();
};

class Rig {
 public:
  Rig() = default;
  explicit Rig(std::vector<RigCamera> cameras) : cameras_(std::move(cameras)) {}

  int cameraCount() const { return static_cast<int>(cameras_.size()); }
  const RigCamera& camera(CameraIndex i) const { return cameras_.at(static_cast<size_t>(i)); }
  RigCamera& camera(CameraIndex i) { return cameras_.at(static_cast<size_t>(i)); }
  const std::vector<RigCamera>& cameras() const { return cameras_; }

  /// World point → pixel of camera i (nullopt behind the camera).
  std::optional<Vec2> project(CameraIndex i, const Vec3& p_world, Mat23* d_pixel_d_world = nullptr) const;
  /// 3×4 matrix mapping homogeneous world points to homogeneous *normalised* image points of
  /// camera i (that is [R | t] of T_cam_world); used by triangulation on undistorted points.
  Eigen::Matrix<double, 3, 4> normalizedProjection(CameraIndex i) const;
  /// Essential matrix E with x_j^T E x_i = 0 for normalised points of cameras i and j.
  Mat3 essential(CameraIndex i, CameraIndex j) const;
  /// T_camj_cami.
  Pose3 relativePose(CameraIndex i, CameraIndex j) const;

 private:
  std::vector<RigCamera> cameras_;
};

/// Stereo calibration file: OpenCV FileStorage YAML with image_width, image_height, K1, D1, K2,
/// D2, R, T in the cv::stereoCalibrate convention (x_cam1 = R · x_cam0 + T, metres) and an
/// optional 4×4 T_world_cam0 (identity when absent). Throws InputError naming file, key, value
/// and rule for anything invalid; a rejected file leaves nothing half-loaded.
Rig loadStereoCalibration(const std::string& path);
void saveStereoCalibration(const std::string& path, const Rig& rig);
/// The checks loadStereoCalibration applies, for rigs built in code.
Violations validateStereoRig(const Rig& rig);

}  // namespace fingertrack
