#pragma once
// Reading of the Low-Cost-Mocap reference calibration (JSON) and of the hand-made frame labels
// of tests/data/lowcostmocap_ir_3cam_singlemarker, shared by the converter and the test.
#include <string>
#include <vector>

#include "fingertrack/camera/rig.hpp"

namespace fingertrack::realdata {

/// The data set's folder inside the source tree.
std::string lowCostMocapDir();

/// Cameras `first` and `second` of the reference calibration as a rig whose world frame is
/// camera `first`'s frame. The authors' extrinsics are P_i = K_i [R_i | t_i] relative to
/// camera 0, so x_cam_i = R_i x_cam0 + t_i.
Rig referenceRig(const std::string& dataset_dir, CameraIndex first, CameraIndex second);

enum class Visibility { kFull, kNone, kCut };

struct FrameLabel {
  CameraIndex camera = 0;
  int frame = 0;
  Visibility visibility = Visibility::kNone;
  Vec2 pixel{0, 0};
};

/// labels.csv: camera,frame,visibility,u_px,v_px,text_u,text_v.
std::vector<FrameLabel> loadLabels(const std::string& path);

std::string imagePath(const std::string& dataset_dir, CameraIndex camera, int frame);

}  // namespace fingertrack::realdata
