#pragma once
// Client helper, header-only: carries a received pose_t forward (or back) to the renderer's
// display time. It depends on nothing but the generated pose_t and <cmath>, so a subscriber can
// copy it; src/lcmtypes/python/pose_extrapolation.py is the same in Python.
//
// Motion model (docs/lcm.md, "Extrapolation"): the finger moves as a rigid body with constant
// velocity `velocity` of the base p0 and constant angular velocity `angular_velocity` (world
// frame); the joint angles stay. With dt = display time − utime and ΔR = exp([ω]× dt):
//   base_position   += velocity · dt
//   every point x of the finger (tip, markers):  x' = base' + ΔR · (x − base)
//   every orientation q (base, tip):             q' = ΔR ⊗ q
// This is exact for such a motion. Uncertainty grows as for an unknown constant error in the
// velocities of standard deviation σ_v (m/s, per axis) and σ_ω (rad/s, per axis):
//   tip_position_covariance += dt² · σ_v² · I
//   orientation_covariance  += dt² · σ_ω² · I
// (the tip's share of σ_ω through the lever arm is neglected). A LOST pose is returned unchanged
// except for its utime.
#include <cmath>
#include <cstdint>

#include "fingertrack/pose_t.hpp"

namespace fingertrack::client {

struct ExtrapolationNoise {
  /// Per-axis σ of the velocity error, m/s: what a hand's acceleration adds between frames.
  double velocity_sigma = 0.5;
  /// Per-axis σ of the angular velocity error, rad/s.
  double angular_velocity_sigma = 5.0;
};

namespace detail {

/// Hamilton product a ⊗ b of (w, x, y, z) quaternions.
inline void quatMultiply(const double a[4], const double b[4], double out[4]) {
  out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
  out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
  out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
  out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}

/// exp of the rotation vector r as a (w, x, y, z) quaternion.
inline void quatFromRotationVector(const double r[3], double out[4]) {
  const double angle = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
  // sin(angle / 2) / angle, by its series where the division loses precision.
  const double s = angle < 1e-8 ? 0.5 - angle * angle / 48.0 : std::sin(angle / 2.0) / angle;
  out[0] = std::cos(angle / 2.0);
  out[1] = r[0] * s;
  out[2] = r[1] * s;
  out[3] = r[2] * s;
}

/// q ⊗ (0, v) ⊗ q*: v rotated by the unit quaternion q.
inline void rotate(const double q[4], const double v[3], double out[3]) {
  // v + 2 w (u × v) + 2 u × (u × v), u the vector part.
  const double u[3] = {q[1], q[2], q[3]};
  const double c[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2],
                       u[0] * v[1] - u[1] * v[0]};
  const double cc[3] = {u[1] * c[2] - u[2] * c[1], u[2] * c[0] - u[0] * c[2],
                        u[0] * c[1] - u[1] * c[0]};
  for (int i = 0; i < 3; ++i) out[i] = v[i] + 2.0 * q[0] * c[i] + 2.0 * cc[i];
}

/// x' = base' + ΔR · (x − base), in place.
inline void movePoint(double x[3], const double base_before[3], const double base_after[3],
                      const double delta[4]) {
  const double offset[3] = {x[0] - base_before[0], x[1] - base_before[1], x[2] - base_before[2]};
  double rotated[3];
  rotate(delta, offset, rotated);
  for (int i = 0; i < 3; ++i) x[i] = base_after[i] + rotated[i];
}

inline void turn(double q[4], const double delta[4]) {
  const double before[4] = {q[0], q[1], q[2], q[3]};
  quatMultiply(delta, before, q);
}

}  // namespace detail

/// Adds dt² σ² I to both covariances: the uncertainty dt seconds away from the pose's time.
inline void growCovariance(pose_t& pose, double dt, const ExtrapolationNoise& noise = {}) {
  const double position_growth = dt * dt * noise.velocity_sigma * noise.velocity_sigma;
  const double orientation_growth =
      dt * dt * noise.angular_velocity_sigma * noise.angular_velocity_sigma;
  for (int i = 0; i < 3; ++i) {
    pose.tip_position_covariance[i][i] += position_growth;
    pose.orientation_covariance[i][i] += orientation_growth;
  }
}

/// The pose at display_utime (µs since the Unix epoch, the clock of pose_t::utime).
inline pose_t extrapolatePose(const pose_t& pose, std::int64_t display_utime,
                              const ExtrapolationNoise& noise = {}) {
  pose_t out = pose;
  out.utime = display_utime;
  if (pose.tracking_state == pose_t::LOST) return out;
  const double dt = static_cast<double>(display_utime - pose.utime) * 1e-6;

  const double rotation_vector[3] = {pose.angular_velocity[0] * dt, pose.angular_velocity[1] * dt,
                                     pose.angular_velocity[2] * dt};
  double delta[4];
  detail::quatFromRotationVector(rotation_vector, delta);
  for (int i = 0; i < 3; ++i) out.base_position[i] = pose.base_position[i] + pose.velocity[i] * dt;
  detail::movePoint(out.tip_position, pose.base_position, out.base_position, delta);
  for (auto& marker : out.markers) detail::movePoint(marker, pose.base_position, out.base_position, delta);
  detail::turn(out.base_orientation, delta);
  detail::turn(out.tip_orientation, delta);

  growCovariance(out, dt, noise);
  return out;
}

}  // namespace fingertrack::client
