#pragma once
// Shared vocabulary of every layer. Units are SI (metres, seconds, radians) unless a name carries
// a suffix (_px, _mm, _us, _ns, _deg); see docs/conventions.md.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>

namespace fingertrack {

/// Nanoseconds on the one clock of a run (host CLOCK_MONOTONIC live, the replay's t_ns offline).
using TimeNs = std::int64_t;

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat2 = Eigen::Matrix2d;
using Mat3 = Eigen::Matrix3d;
using Mat23 = Eigen::Matrix<double, 2, 3>;
/// Rigid transform named T_a_b: p_a = T_a_b * p_b.
using Pose3 = Eigen::Isometry3d;
/// Hamilton quaternion, stored and printed as (w, x, y, z).
using Quat = Eigen::Quaterniond;

/// Index of a camera in the rig; never a left/right pair of fields.
using CameraIndex = int;

/// The four balls of the glove, from the knuckle (p0) to the fingertip (p3).
inline constexpr int kMarkerCount = 4;

constexpr double kPi = 3.14159265358979323846;

/// [v]×, the matrix with [v]× w = v × w.
inline Mat3 skew(const Vec3& v) {
  Mat3 s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}
constexpr double degToRad(double deg) { return deg * kPi / 180.0; }
constexpr double radToDeg(double rad) { return rad * 180.0 / kPi; }

}  // namespace fingertrack
