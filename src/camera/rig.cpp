#include "fingertrack/camera/rig.hpp"

#include <cmath>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/core/yaml_file.hpp"

namespace fingertrack {
namespace {

constexpr double kRotationTolerance = 1e-6;
constexpr double kMinBaseline = 1e-3;

bool isRotation(const Mat3& r) {
  return ((r.transpose() * r - Mat3::Identity()).cwiseAbs().maxCoeff() < kRotationTolerance) &&
         std::abs(r.determinant() - 1.0) < kRotationTolerance;
}

std::string describeMatrix(const Eigen::MatrixXd& m) {
  std::string text = "[";
  for (int r = 0; r < m.rows(); ++r) {
    for (int c = 0; c < m.cols(); ++c) {
      if (r || c) text += (c ? ", " : "; ");
      text += formatValue(m(r, c));
    }
  }
  return text + "]";
}

void checkPose(Checks& checks, const std::string& key, const Pose3& pose) {
  checks.require(pose.matrix().allFinite(), key, describeMatrix(pose.matrix()),
                 "must hold finite numbers");
  checks.require(isRotation(pose.linear()), key, describeMatrix(pose.linear()),
                 "rotation part must be orthonormal with determinant +1 (tolerance 1e-6)");
}

CameraIntrinsics readIntrinsics(const YamlMap& file, const std::string& k_key,
                                const std::string& d_key, int width, int height) {
  const Eigen::MatrixXd k = file.matrix(k_key, 3, 3);
  if (k(0, 1) != 0.0 || k(1, 0) != 0.0 || k(2, 0) != 0.0 || k(2, 1) != 0.0 || k(2, 2) != 1.0) {
    file.fail(k_key, describeMatrix(k), "must be [fx, 0, cx; 0, fy, cy; 0, 0, 1] (no skew)");
  }
  CameraIntrinsics in;
  in.width_px = width;
  in.height_px = height;
  in.fx_px = k(0, 0);
  in.fy_px = k(1, 1);
  in.cx_px = k(0, 2);
  in.cy_px = k(1, 2);
  const Eigen::VectorXd d = file.vector(d_key, 5);
  for (int i = 0; i < 5; ++i) in.distortion[static_cast<size_t>(i)] = d(i);
  // Report intrinsics problems against the matrix key the user has to edit.
  for (const Violation& v : in.validate()) {
    const bool is_distortion = v.key.size() == 2 && (v.key[0] == 'k' || v.key[0] == 'p');
    const bool is_size = v.key.rfind("image_", 0) == 0;
    file.fail(is_size ? v.key : (is_distortion ? d_key : k_key) + " (" + v.key + ")", v.value,
              v.rule);
  }
  return in;
}

}  // namespace

std::optional<Vec2> Rig::project(CameraIndex i, const Vec3& p_world, Mat23* d_pixel_d_world) const {
  const RigCamera& cam = camera(i);
  const Pose3 T_cam_world = cam.T_world_cam.inverse();
  const std::optional<Vec2> pixel = cam.model.project(T_cam_world * p_world, d_pixel_d_world);
  if (pixel && d_pixel_d_world) *d_pixel_d_world = *d_pixel_d_world * T_cam_world.linear();
  return pixel;
}

Eigen::Matrix<double, 3, 4> Rig::normalizedProjection(CameraIndex i) const {
  return camera(i).T_world_cam.inverse().matrix().topRows<3>();
}

Pose3 Rig::relativePose(CameraIndex i, CameraIndex j) const {
  return camera(j).T_world_cam.inverse() * camera(i).T_world_cam;
}

Mat3 Rig::essential(CameraIndex i, CameraIndex j) const {
  const Pose3 T_j_i = relativePose(i, j);
  return skew(T_j_i.translation()) * T_j_i.linear();
}

Violations validateStereoRig(const Rig& rig) {
  Checks checks;
  checks.require(rig.cameraCount() == 2, "cameras", std::to_string(rig.cameraCount()),
                 "a stereo calibration holds exactly 2 cameras");
  if (rig.cameraCount() != 2) return checks.take();
  for (CameraIndex i = 0; i < 2; ++i) {
    for (Violation v : rig.camera(i).model.intrinsics().validate()) {
      v.key = "camera" + std::to_string(i) + "." + v.key;
      checks.require(false, v.key, v.value, v.rule);
    }
    checkPose(checks, "T_world_cam" + std::to_string(i), rig.camera(i).T_world_cam);
  }
  const double baseline = rig.relativePose(0, 1).translation().norm();
  checks.require(baseline > kMinBaseline, "T", formatValue(baseline) + " m",
                 "baseline must be > 1 mm");
  return checks.take();
}

Rig loadStereoCalibration(const std::string& path) {
  const YamlMap file = YamlMap::openFile(path);
  const int width = file.integer("image_width");
  const int height = file.integer("image_height");
  if (width < 1 || width > 16384) file.fail("image_width", std::to_string(width), "must be in [1, 16384]");
  if (height < 1 || height > 16384) file.fail("image_height", std::to_string(height), "must be in [1, 16384]");
  const CameraIntrinsics in0 = readIntrinsics(file, "K1", "D1", width, height);
  const CameraIntrinsics in1 = readIntrinsics(file, "K2", "D2", width, height);

  const Mat3 r = file.matrix("R", 3, 3);
  if (!isRotation(r)) {
    file.fail("R", describeMatrix(r), "must be orthonormal with determinant +1 (tolerance 1e-6)");
  }
  const Vec3 t = file.vector("T", 3);
  if (!(t.norm() > kMinBaseline)) {
    file.fail("T", describeMatrix(t.transpose()), "baseline |T| must be > 1 mm (T is in metres)");
  }
  Pose3 T_world_cam0 = Pose3::Identity();
  if (const auto m = file.optionalMatrix("T_world_cam0", 4, 4)) {
    if ((m->row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-9) {
      file.fail("T_world_cam0", describeMatrix(*m), "last row must be [0, 0, 0, 1]");
    }
    const Mat3 rotation = m->topLeftCorner<3, 3>();
    if (!isRotation(rotation)) {
      file.fail("T_world_cam0", describeMatrix(*m),
                "rotation part must be orthonormal with determinant +1 (tolerance 1e-6)");
    }
    T_world_cam0.matrix() = *m;
  }
  file.rejectUnknownKeys();

  Pose3 T_cam1_cam0 = Pose3::Identity();
  T_cam1_cam0.linear() = r;
  T_cam1_cam0.translation() = t;
  return Rig({RigCamera{CameraModel(in0), T_world_cam0},
              RigCamera{CameraModel(in1), T_world_cam0 * T_cam1_cam0.inverse()}});
}

void saveStereoCalibration(const std::string& path, const Rig& rig) {
  throwIfInvalid(path, validateStereoRig(rig));
  const CameraIntrinsics& in0 = rig.camera(0).model.intrinsics();
  const CameraIntrinsics& in1 = rig.camera(1).model.intrinsics();
  if (in0.width_px != in1.width_px || in0.height_px != in1.height_px) {
    throw InputError(path, "image_width", std::to_string(in1.width_px),
                     "both cameras of a stereo calibration file must have the same image size");
  }
  const Pose3 T_cam1_cam0 = rig.relativePose(0, 1);
  auto distortion = [](const CameraIntrinsics& in) {
    return Eigen::MatrixXd(Eigen::Map<const Eigen::Matrix<double, 1, 5>>(in.distortion.data()));
  };
  YamlWriter out(path);
  out.comment("fingertrack stereo calibration (cv::stereoCalibrate convention):");
  out.comment("x_cam1 = R * x_cam0 + T, metres; p_world = T_world_cam0 * p_cam0.");
  out.integer("image_width", in0.width_px).integer("image_height", in0.height_px);
  out.matrix("K1", in0.K()).matrix("D1", distortion(in0));
  out.matrix("K2", in1.K()).matrix("D2", distortion(in1));
  out.matrix("R", T_cam1_cam0.linear()).matrix("T", T_cam1_cam0.translation());
  out.matrix("T_world_cam0", rig.camera(0).T_world_cam.matrix());
  out.close();
}

}  // namespace fingertrack
