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

}  // namespace fingertrack::testing
