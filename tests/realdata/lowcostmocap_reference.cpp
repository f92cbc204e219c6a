#include "lowcostmocap_reference.hpp"

#include <fstream>
#include <sstream>
#include <stdexcept>

#include <opencv2/core/persistence.hpp>

namespace fingertrack::realdata {
namespace {

std::string readText(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

/// OpenCV's JSON reader wants a map at the top, and camera-params.json is a list.
cv::FileStorage openJsonList(const std::string& path) {
  return cv::FileStorage("{\"list\": " + readText(path) + "}",
                         cv::FileStorage::READ | cv::FileStorage::MEMORY |
                             cv::FileStorage::FORMAT_JSON);
}

Eigen::MatrixXd readMatrix(const cv::FileNode& rows_node, int rows, int cols) {
  if (static_cast<int>(rows_node.size()) != rows) throw std::runtime_error("bad matrix rows");
  Eigen::MatrixXd m(rows, cols);
  for (int r = 0; r < rows; ++r) {
    const cv::FileNode row = rows_node[r];
    for (int c = 0; c < cols; ++c) m(r, c) = cols == 1 && row.isReal() ? row.real() : row[c].real();
  }
  return m;
}

CameraIntrinsics readIntrinsics(const cv::FileNode& camera) {
  const Eigen::MatrixXd k = readMatrix(camera["intrinsic_matrix"], 3, 3);
  CameraIntrinsics in;
  in.width_px = 640;
  in.height_px = 480;
  in.fx_px = k(0, 0);
  in.fy_px = k(1, 1);
  in.cx_px = k(0, 2);
  in.cy_px = k(1, 2);
  const cv::FileNode d = camera["distortion_coef"];
  for (int i = 0; i < 5; ++i) in.distortion[static_cast<size_t>(i)] = d[i].real();
  return in;
}

/// T_cam_cam0 of camera i from the authors' P_i = K_i [R_i | t_i].
Pose3 readCameraFromCamera0(const cv::FileNode& pose) {
  Pose3 T_cam_cam0 = Pose3::Identity();
  T_cam_cam0.linear() = readMatrix(pose["R"], 3, 3);
  T_cam_cam0.translation() = readMatrix(pose["t"], 3, 1);
  return T_cam_cam0;
}

}  // namespace

std::string lowCostMocapDir() { return std::string(FT_TEST_DATA_DIR) + "/lowcostmocap_ir_3cam_singlemarker"; }

Rig referenceRig(const std::string& dataset_dir, CameraIndex first, CameraIndex second) {
  const cv::FileStorage params =
      openJsonList(dataset_dir + "/reference_calibration/camera-params.json");
  const cv::FileStorage poses(dataset_dir + "/reference_calibration/DERIVED_camera_poses.json",
                              cv::FileStorage::READ | cv::FileStorage::FORMAT_JSON);
  if (!params.isOpened() || !poses.isOpened()) throw std::runtime_error("reference calibration");
  const cv::FileNode cameras = params["list"];
  const cv::FileNode extrinsics = poses["cameras"];
  const Pose3 T_first_cam0 = readCameraFromCamera0(extrinsics[first]);
  const Pose3 T_second_cam0 = readCameraFromCamera0(extrinsics[second]);
  // World = camera `first`: T_world_second = T_first_cam0 · T_cam0_second.
  return Rig({RigCamera{CameraModel(readIntrinsics(cameras[first])), Pose3::Identity()},
              RigCamera{CameraModel(readIntrinsics(cameras[second])),
                        T_first_cam0 * T_second_cam0.inverse()}});
}

std::vector<FrameLabel> loadLabels(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::string line;
  std::getline(in, line);
  if (line.rfind("camera,frame,visibility,u_px,v_px", 0) != 0) {
    throw std::runtime_error(path + ": unexpected header " + line);
  }
  std::vector<FrameLabel> labels;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    std::stringstream fields(line);
    std::string camera, frame, visibility, u, v;
    std::getline(fields, camera, ',');
    std::getline(fields, frame, ',');
    std::getline(fields, visibility, ',');
    std::getline(fields, u, ',');
    std::getline(fields, v, ',');
    FrameLabel label;
    label.camera = std::stoi(camera);
    label.frame = std::stoi(frame);
    if (visibility == "full") {
      label.visibility = Visibility::kFull;
    } else if (visibility == "none") {
      label.visibility = Visibility::kNone;
    } else if (visibility == "cut") {
      label.visibility = Visibility::kCut;
    } else {
      throw std::runtime_error(path + ": unknown visibility " + visibility);
    }
    label.pixel = Vec2(std::stod(u), std::stod(v));
    labels.push_back(label);
  }
  return labels;
}

std::string imagePath(const std::string& dataset_dir, CameraIndex camera, int frame) {
  return dataset_dir + "/camera_" + std::to_string(camera) + "/image_" + std::to_string(frame) +
         ".jpg";
}

}  // namespace fingertrack::realdata
