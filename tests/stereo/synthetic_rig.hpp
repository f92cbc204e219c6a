#pragma once
// Synthetic converging rig for the stereo and matching tests: cameras about one metre from the
// world origin looking at it, 1280×1024, f ≈ 1100 px, with distortion. The two cameras get
// slightly different intrinsics so that mixing up camera a and b cannot go unnoticed.
#include <cmath>
#include <random>
#include <vector>

#include "fingertrack/camera/rig.hpp"

namespace fingertrack::testing {

struct SyntheticRigSpec {
  /// Angle between the optical axes of successive cameras (all aim at the origin).
  double separation_deg = 75.0;
  double distance = 1.0;
  /// Elevation of the cameras above the world xy plane.
  double elevation_deg = 35.0;
  int camera_count = 2;
};

inline CameraIntrinsics syntheticIntrinsics(int camera) {
  CameraIntrinsics in;
  in.width_px = 1280;
  in.height_px = 1024;
  in.fx_px = 1100.0 + 6.0 * camera;
  in.fy_px = 1098.0 + 6.0 * camera;
  in.cx_px = 641.3 - 3.0 * camera;
  in.cy_px = 509.8 + 2.0 * camera;
  in.distortion = {-0.12 + 0.01 * camera, 0.05, 4e-4, -3e-4, 0.0};
  return in;
}

/// Camera at `centre` looking at the world origin, image "up" towards world +z.
inline Pose3 lookingAtOrigin(const Vec3& centre) {
  const Vec3 forward = -centre.normalized();
  const Vec3 right = forward.cross(Vec3::UnitZ()).normalized();
  Pose3 T_world_cam = Pose3::Identity();
  T_world_cam.linear() << right, forward.cross(right), forward;
  T_world_cam.translation() = centre;
  return T_world_cam;
}

inline Rig makeSyntheticRig(const SyntheticRigSpec& spec = {}) {
  // Cameras on a horizontal circle at equal elevation: the azimuth step that gives the
  // requested angle between two optical axes.
  const double elevation = degToRad(spec.elevation_deg);
  const double cos_step = (std::cos(degToRad(spec.separation_deg)) -
                           std::sin(elevation) * std::sin(elevation)) /
                          (std::cos(elevation) * std::cos(elevation));
  const double azimuth_step = std::acos(cos_step);
  std::vector<RigCamera> cameras;
  for (int i = 0; i < spec.camera_count; ++i) {
    const double azimuth = -0.5 * azimuth_step + azimuth_step * i;
    const Vec3 centre = spec.distance * Vec3(std::cos(elevation) * std::cos(azimuth),
                                             std::cos(elevation) * std::sin(azimuth),
                                             std::sin(elevation));
    cameras.push_back({CameraModel(syntheticIntrinsics(i)), lookingAtOrigin(centre)});
  }
  return Rig(std::move(cameras));
}

/// A world point that every camera of the rig sees at least `margin_px` inside its image.
inline bool visibleInAll(const Rig& rig, const Vec3& p_world, double margin_px) {
  for (int i = 0; i < rig.cameraCount(); ++i) {
    const std::optional<Vec2> pixel = rig.project(i, p_world);
    if (!pixel || !rig.camera(i).model.inImage(*pixel, margin_px)) return false;
  }
  return true;
}

inline Vec3 uniformInBox(std::mt19937_64& rng, const Vec3& half_extent) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  return Vec3(unit(rng), unit(rng), unit(rng)).cwiseProduct(half_extent);
}

inline Rig withDistortion(const Rig& rig, double k1, double k2) {
  std::vector<RigCamera> cameras;
  for (int i = 0; i < rig.cameraCount(); ++i) {
    CameraIntrinsics intrinsics = rig.camera(i).model.intrinsics();
    intrinsics.distortion[0] = k1;
    intrinsics.distortion[1] = k2;
    cameras.push_back({CameraModel(intrinsics), rig.camera(i).T_world_cam});
  }
  return Rig(std::move(cameras));
}

/// Two cameras with the same orientation side by side: the epipole is at infinity.
inline Rig parallelRig() {
  std::vector<RigCamera> cameras;
  for (int i = 0; i < 2; ++i) {
    Pose3 T_world_cam = Pose3::Identity();
    T_world_cam.translation() = Vec3(-0.125 + 0.25 * i, 0.0, -1.0);
    T_world_cam.linear() << 1, 0, 0, 0, 1, 0, 0, 0, 1;
    cameras.push_back({CameraModel(syntheticIntrinsics(i)), T_world_cam});
  }
  return Rig(std::move(cameras));
}

/// The camera pairs the stereo tests run on: converging rigs at 40–110°, a pair of a
/// three-camera rig, strong barrel and pincushion lenses (one reversed) and a parallel rig.
struct RigCase {
  const char* name;
  Rig rig;
  CameraIndex a, b;
};

inline std::vector<RigCase> rigCases() {
  std::vector<RigCase> cases;
  for (const double separation : {40.0, 75.0, 110.0}) {
    SyntheticRigSpec spec;
    spec.separation_deg = separation;
    cases.push_back({"converging", makeSyntheticRig(spec), 0, 1});
  }
  SyntheticRigSpec three;
  three.camera_count = 3;
  three.separation_deg = 60.0;
  cases.push_back({"three cameras, 2 → 0", makeSyntheticRig(three), 2, 0});
  cases.push_back({"strong barrel", withDistortion(makeSyntheticRig(), -0.35, 0.12), 0, 1});
  cases.push_back({"pincushion", withDistortion(makeSyntheticRig(), 0.2, 0.05), 1, 0});
  cases.push_back({"parallel", parallelRig(), 0, 1});
  return cases;
}

}  // namespace fingertrack::testing
