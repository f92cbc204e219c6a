#pragma once
// State layout of the finger filter (docs/filter.md, "State"). The nominal state keeps the
// orientation as a unit quaternion; the covariance lives on a 19-dimensional error state in which
// the orientation error is a 3-vector δθ with right perturbation, R_true = R · Exp(δθ), so δθ and
// the angular velocity ω are both expressed in the finger base frame.
#include <Eigen/Core>

#include "fingertrack/core/types.hpp"
#include "fingertrack/model/glove.hpp"

namespace fingertrack {

/// First index of each block of the error state (and of its covariance).
struct StateIndex {
  /// p0 in the world frame, metres.
  static constexpr int kPosition = 0;
  /// dp0/dt in the world frame, m/s.
  static constexpr int kVelocity = 3;
  /// d²p0/dt² in the world frame, m/s².
  static constexpr int kAcceleration = 6;
  /// δθ of R_world_base (right perturbation, base frame), radians.
  static constexpr int kOrientation = 9;
  /// ω in the base frame (dR/dt = R [ω]×), rad/s.
  static constexpr int kAngularVelocity = 12;
  /// Flexion at p1 and at p2, radians.
  static constexpr int kAlpha = 15;
  static constexpr int kBeta = 16;
  /// dα/dt and dβ/dt, rad/s (constant-rate joint model; unobserved constants in random-walk mode).
  static constexpr int kAlphaRate = 17;
  static constexpr int kBetaRate = 18;
  static constexpr int kDim = 19;
};

inline constexpr int kStateDim = StateIndex::kDim;

using StateVector = Eigen::Matrix<double, kStateDim, 1>;
using StateMatrix = Eigen::Matrix<double, kStateDim, kStateDim>;

/// Nominal (mean) state.
struct FilterState {
  Vec3 position = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 acceleration = Vec3::Zero();
  /// R_world_base.
  Quat orientation = Quat::Identity();
  /// Base frame.
  Vec3 angular_velocity = Vec3::Zero();
  double alpha = 0.0;
  double beta = 0.0;
  double alpha_rate = 0.0;
  double beta_rate = 0.0;

  bool allFinite() const;
};

/// x ⊞ δ: additive on every block except the orientation, R · Exp(δθ) there.
FilterState boxplus(const FilterState& x, const StateVector& delta);
/// a ⊟ b, the inverse of ⊞: boxplus(b, boxminus(a, b)) == a (orientation: Log(R_bᵀ R_a)).
StateVector boxminus(const FilterState& a, const FilterState& b);

/// The glove's chain pose held by a state.
ChainPose chainPose(const FilterState& x);
/// A state at rest at the given chain pose (velocities, accelerations and joint rates zero).
FilterState stateAtRest(const ChainPose& pose);

namespace so3 {

/// [v]× lives in core (fingertrack::skew); so3 code names it unqualified.
using fingertrack::skew;
/// Rotation vector → rotation matrix (Rodrigues).
Mat3 exp(const Vec3& phi);
Quat expQuat(const Vec3& phi);
/// Rotation → rotation vector with angle in [0, π].
Vec3 log(const Mat3& rotation);
/// Right Jacobian: Exp(φ + δ) ≈ Exp(φ) · Exp(Jr(φ) δ).
Mat3 rightJacobian(const Vec3& phi);

}  // namespace so3
}  // namespace fingertrack
