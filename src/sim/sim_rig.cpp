#include "fingertrack/sim/sim_rig.hpp"

#include <cmath>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack::sim {
namespace {

/// Azimuth difference that gives the requested angle between two optical axes that both have
/// the same elevation; NaN when no such difference exists.
double azimuthSpreadRad(double separation_rad, double elevation_rad) {
  const double s = std::sin(elevation_rad);
  const double c = std::cos(elevation_rad);
  const double cos_spread = (std::cos(separation_rad) - s * s) / (c * c);
  if (cos_spread < -1.0 || cos_spread > 1.0) return std::nan("");
  return std::acos(cos_spread);
}

/// Camera looking along `forward` with image "up" as close to world +z as possible.
Mat3 lookRotation(const Vec3& forward) {
  const Vec3 z = forward.normalized();
  const Vec3 x = z.cross(Vec3::UnitZ()).normalized();
  const Vec3 y = z.cross(x);
  Mat3 R;
  R.col(0) = x;
  R.col(1) = y;
  R.col(2) = z;
  return R;
}

Vec3 horizontalDirection(double azimuth_rad) {
  return {std::cos(azimuth_rad), std::sin(azimuth_rad), 0.0};
}

}  // namespace

Violations SimRigOptions::validate() const {
  Checks c;
  c.atLeast("width_px", width_px, 16).atLeast("height_px", height_px, 16);
  c.inRange("hfov_deg", hfov_deg, 10.0, 150.0);
  for (size_t i = 0; i < distortion.size(); ++i) c.inRange("distortion[" + std::to_string(i) + "]", distortion[i], -1.0, 1.0);
  c.finite("principal_offset_x_px", principal_offset_x_px)
      .finite("principal_offset_y_px", principal_offset_y_px);
  c.finite("workspace_centre.x", workspace_centre.x())
      .finite("workspace_centre.y", workspace_centre.y())
      .finite("workspace_centre.z", workspace_centre.z());
  c.inRange("camera_distance", camera_distance, 0.2, 10.0);
  c.inRange("separation_deg", separation_deg, 5.0, 150.0);
  c.inRange("elevation_deg", elevation_deg, 0.0, 89.0);
  c.finite("azimuth_deg", azimuth_deg);
  if (!near_parallel) {
    c.require(std::isfinite(azimuthSpreadRad(degToRad(separation_deg), degToRad(elevation_deg))),
              "separation_deg", formatValue(separation_deg),
              "must be reachable at elevation_deg " + formatValue(elevation_deg) +
                  " (at most 180 - 2 * elevation_deg)");
  }
  c.inRange("near_parallel_baseline", near_parallel_baseline, 0.01, 2.0);
  c.inRange("near_parallel_toe_in_deg", near_parallel_toe_in_deg, -10.0, 10.0);
  return c.take();
}

Rig makeRig(const SimRigOptions& o) {
  throwIfInvalid("SimRigOptions", o.validate());
  CameraIntrinsics base;
  base.width_px = o.width_px;
  base.height_px = o.height_px;
  base.fx_px = 0.5 * o.width_px / std::tan(0.5 * degToRad(o.hfov_deg));
  base.fy_px = base.fx_px;
  base.distortion = o.distortion;
  const double cx = 0.5 * (o.width_px - 1);
  const double cy = 0.5 * (o.height_px - 1);

  const double elevation = degToRad(o.elevation_deg);
  const double azimuth = degToRad(o.azimuth_deg);
  std::vector<RigCamera> cameras(2);
  for (int i = 0; i < 2; ++i) {
    const double side = i == 0 ? 1.0 : -1.0;
    CameraIntrinsics in = base;
    in.cx_px = cx + side * o.principal_offset_x_px;
    in.cy_px = cy + side * o.principal_offset_y_px;
    Vec3 position;
    Mat3 R;
    if (o.near_parallel) {
      // Both cameras stand where the converging rig's bisector camera would, shifted sideways.
      const Vec3 out = std::cos(elevation) * horizontalDirection(azimuth) +
                       std::sin(elevation) * Vec3::UnitZ();
      const Vec3 sideways = Vec3::UnitZ().cross(out).normalized();
      position = o.workspace_centre + o.camera_distance * out +
                 side * 0.5 * o.near_parallel_baseline * sideways;
      // Toe in within the plane of the baseline and the bisector, so the axes meet in front.
      const double toe_in = degToRad(o.near_parallel_toe_in_deg);
      R = lookRotation(-std::cos(toe_in) * out - side * std::sin(toe_in) * sideways);
    } else {
      const double spread = azimuthSpreadRad(degToRad(o.separation_deg), elevation);
      const double camera_azimuth = azimuth + side * 0.5 * spread;
      const Vec3 out = std::cos(elevation) * horizontalDirection(camera_azimuth) +
                       std::sin(elevation) * Vec3::UnitZ();
      position = o.workspace_centre + o.camera_distance * out;
      R = lookRotation(-out);
    }
    cameras[static_cast<size_t>(i)].model = CameraModel(in);
    Pose3 T = Pose3::Identity();
    T.linear() = R;
    T.translation() = position;
    cameras[static_cast<size_t>(i)].T_world_cam = T;
  }
  return Rig(std::move(cameras));
}

}  // namespace fingertrack::sim
