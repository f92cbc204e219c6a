#include "fingertrack/calibration/table_frame.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/stereo/epipolar.hpp"

namespace fingertrack::calibration {

Violations TableFrameOptions::validate() const {
  Checks checks;
  checks.inRange("marker_height_m", marker_height_m, 0.0, 0.5)
      .inRange("min_axis_m", min_axis_m, 1e-4, 10.0)
      .inRange("max_skew_deg", max_skew_deg, 0.0, 89.0)
      .atLeast("min_samples", min_samples, 1);
  return checks.take();
}

std::optional<Vec3> triangulateSample(const Rig& rig, const PointSample& sample) {
  std::array<TriangulationInput, 2> observations;
  for (CameraIndex c = 0; c < 2; ++c) {
    const auto ci = static_cast<std::size_t>(c);
    observations[ci].camera = c;
    observations[ci].point.pixel = sample.pixel[ci];
    observations[ci].point.normalized = rig.camera(c).model.pixelToNormalized(sample.pixel[ci]);
  }
  return triangulate(rig, observations);
}

Vec3 restingMarkerPosition(const Rig& rig, std::span<const PointSample> samples,
                           const TableFrameOptions& options, const std::string& source) {
  throwIfInvalid("TableFrameOptions", options.validate());
  std::array<std::vector<double>, 3> coordinates;
  for (const PointSample& sample : samples) {
    if (const std::optional<Vec3> p = triangulateSample(rig, sample))
      for (int k = 0; k < 3; ++k) coordinates[static_cast<std::size_t>(k)].push_back((*p)[k]);
  }
  const auto found = static_cast<int>(coordinates[0].size());
  if (found < options.min_samples)
    throw InputError(source, "samples", std::to_string(found),
                     "the marker must be seen by both cameras in at least " +
                         std::to_string(options.min_samples) + " samples");
  Vec3 median;
  for (int k = 0; k < 3; ++k) {
    auto& values = coordinates[static_cast<std::size_t>(k)];
    const auto middle = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
    std::nth_element(values.begin(), middle, values.end());
    median[k] = *middle;
  }
  return median;
}

Pose3 tableFrame(const Rig& rig, const Vec3& origin, const Vec3& on_x, const Vec3& on_y,
                 const TableFrameOptions& options, const std::string& source) {
  throwIfInvalid("TableFrameOptions", options.validate());
  const Vec3 x_axis = on_x - origin;
  const Vec3 y_axis = on_y - origin;
  if (x_axis.norm() < options.min_axis_m)
    throw InputError(source, "+x spot", formatValue(x_axis.norm()) + " m from the origin",
                     "must be at least " + formatValue(options.min_axis_m) + " m away");
  if (y_axis.norm() < options.min_axis_m)
    throw InputError(source, "+y spot", formatValue(y_axis.norm()) + " m from the origin",
                     "must be at least " + formatValue(options.min_axis_m) + " m away");
  const double angle_deg = radToDeg(std::acos(std::clamp(x_axis.normalized().dot(y_axis.normalized()), -1.0, 1.0)));
  if (std::abs(angle_deg - 90.0) > options.max_skew_deg)
    throw InputError(source, "angle between the axes", formatValue(angle_deg) + " deg",
                     "must be within " + formatValue(options.max_skew_deg) + " deg of 90");
  Mat3 R_cam0_world;
  R_cam0_world.col(0) = x_axis.normalized();
  R_cam0_world.col(2) = x_axis.cross(y_axis).normalized();
  R_cam0_world.col(1) = R_cam0_world.col(2).cross(R_cam0_world.col(0));
  // The spots are in the rig's world frame; express the new frame relative to camera 0.
  const Pose3 T_rig_cam0 = rig.camera(0).T_world_cam;
  Pose3 T_rig_world = Pose3::Identity();
  T_rig_world.linear() = R_cam0_world;
  T_rig_world.translation() = origin - options.marker_height_m * R_cam0_world.col(2);
  const Pose3 T_world_cam0 = T_rig_world.inverse() * T_rig_cam0;
  for (CameraIndex c = 0; c < rig.cameraCount(); ++c) {
    const Vec3 centre = T_rig_world.inverse() * rig.camera(c).T_world_cam.translation();
    if (centre.z() <= 0.0)
      throw InputError(source, "camera " + std::to_string(c) + " height",
                       formatValue(centre.z()) + " m",
                       "must be above the table: were the +x and +y spots swapped?");
  }
  return T_world_cam0;
}

Rig withWorldFrame(const Rig& rig, const Pose3& T_world_cam0) {
  Rig moved = rig;
  const Pose3 T_cam0_rig = rig.camera(0).T_world_cam.inverse();
  for (CameraIndex c = 0; c < rig.cameraCount(); ++c)
    moved.camera(c).T_world_cam = T_world_cam0 * T_cam0_rig * rig.camera(c).T_world_cam;
  return moved;
}

}  // namespace fingertrack::calibration
