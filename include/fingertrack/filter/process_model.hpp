#pragma once
// Process model of the finger filter (docs/filter.md, "Process model"): constant acceleration of
// p0, constant angular velocity of the base frame and, for the joints, either constant rates or
// the paper's random walk on the angles. Each piece is a pure function so that it can be checked
// on its own against numeric differences.
#include "fingertrack/core/validation.hpp"
#include "fingertrack/filter/state.hpp"

namespace fingertrack {

enum class JointModel {
  /// α, β driven by α̇, β̇ which are random walks (white angular acceleration); follows flexion
  /// cycles without lag.
  kConstantRate,
  /// The paper's time update: α, β are random walks; α̇, β̇ stay zero and uncoupled.
  kRandomWalk,
};

/// Process noise as square roots of the power spectral densities of the driving white noise.
struct ProcessModelOptions {
  /// White jerk on p0, m/s³/√Hz (= m/s^2.5).
  double jerk_noise = 10.0;
  /// White angular acceleration of the base frame, rad/s²/√Hz (= rad/s^1.5).
  double angular_acceleration_noise = 4.0;
  JointModel joint_model = JointModel::kConstantRate;
  /// kConstantRate: white joint angular acceleration, rad/s²/√Hz.
  double joint_acceleration_noise = 10.0;
  /// kRandomWalk: white joint angular rate, rad/s/√Hz (= rad/s^0.5).
  double joint_rate_noise = 3.0;

  Violations validate() const;
};

/// x(t + dt) without noise: p += v dt + a dt²/2, v += a dt, R ← R · Exp(ω dt), α += α̇ dt, ….
FilterState propagateState(const FilterState& x, double dt, JointModel joint_model) noexcept;

/// F = ∂(f(x ⊞ δ) ⊟ f(x)) / ∂δ at δ = 0, the error-state transition over dt.
void processJacobian(const FilterState& x, double dt, JointModel joint_model,
                     StateMatrix& F) noexcept;

/// The entries of F that are not those of the identity (docs/filter.md, "Process model"): F is
/// kept in this form so that the covariance propagation works on blocks instead of a dense
/// 19×19 triple product.
struct ProcessTransition {
  double dt = 0.0;
  /// ∂δθ'/∂δθ = Exp(ω dt)ᵀ and ∂δθ'/∂δω = Jr(ω dt) dt.
  Mat3 orientation_from_orientation = Mat3::Identity();
  Mat3 orientation_from_angular_velocity = Mat3::Zero();
  /// Constant-rate joints: ∂α'/∂α̇ = ∂β'/∂β̇ = dt.
  bool joint_rates = false;
};

ProcessTransition processTransition(const FilterState& x, double dt,
                                    JointModel joint_model) noexcept;

/// Q over dt as the coefficients of its blocks (docs/filter.md, "Process model"): each position,
/// velocity, acceleration, orientation and angular-velocity coefficient is that block's value on
/// every axis (Q is diagonal per block), the joint coefficients hold for α and β alike. With the
/// random-walk joints only joint_joint is used. Q only depends on dt, so a filter keeps these
/// twelve numbers per frame interval instead of a 19×19 matrix.
struct ProcessNoise {
  double position_position = 0.0, position_velocity = 0.0, position_acceleration = 0.0;
  double velocity_velocity = 0.0, velocity_acceleration = 0.0, acceleration_acceleration = 0.0;
  double orientation_orientation = 0.0, orientation_angular_velocity = 0.0;
  double angular_velocity_angular_velocity = 0.0;
  double joint_joint = 0.0, joint_rate = 0.0, rate_rate = 0.0;
};

/// Q over dt: the covariance the white noise accumulates (discretised exactly for the linear
/// blocks, with the rotation block's small-angle coupling neglected; docs/filter.md).
ProcessNoise processNoiseBlocks(const ProcessModelOptions& options, double dt) noexcept;
/// P += Q.
void addProcessNoise(const ProcessNoise& noise, StateMatrix& P) noexcept;
/// The dense Q of processNoiseBlocks().
void processNoise(const ProcessModelOptions& options, double dt, StateMatrix& Q) noexcept;

/// P ← F P Fᵀ + Q in place, by blocks (equal to the dense product up to rounding); P must be
/// symmetric and comes out exactly symmetric.
void propagateCovariance(const ProcessTransition& transition, const ProcessNoise& noise,
                         StateMatrix& P) noexcept;

}  // namespace fingertrack
