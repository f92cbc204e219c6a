#include "fingertrack/filter/process_model.hpp"

#include <utility>

namespace fingertrack {

Violations ProcessModelOptions::validate() const {
  Checks checks;
  checks.positive("jerk_noise", jerk_noise);
  checks.positive("angular_acceleration_noise", angular_acceleration_noise);
  checks.positive("joint_acceleration_noise", joint_acceleration_noise);
  checks.positive("joint_rate_noise", joint_rate_noise);
  return checks.take();
}

FilterState propagateState(const FilterState& x, double dt, JointModel joint_model) noexcept {
  FilterState y = x;
  y.position = x.position + dt * x.velocity + (0.5 * dt * dt) * x.acceleration;
  y.velocity = x.velocity + dt * x.acceleration;
  y.orientation = (x.orientation * so3::expQuat(dt * x.angular_velocity)).normalized();
  if (joint_model == JointModel::kConstantRate) {
    y.alpha = x.alpha + dt * x.alpha_rate;
    y.beta = x.beta + dt * x.beta_rate;
  }
  return y;
}

ProcessTransition processTransition(const FilterState& x, double dt,
                                    JointModel joint_model) noexcept {
  // R' Exp(δθ') = R Exp(δθ) Exp((ω + δω) dt)  ⇒  δθ' = Exp(ω dt)ᵀ δθ + Jr(ω dt) dt δω.
  const Vec3 phi = dt * x.angular_velocity;
  ProcessTransition transition;
  transition.dt = dt;
  transition.orientation_from_orientation = so3::exp(phi).transpose();
  transition.orientation_from_angular_velocity = dt * so3::rightJacobian(phi);
  transition.joint_rates = joint_model == JointModel::kConstantRate;
  return transition;
}

void processJacobian(const FilterState& x, double dt, JointModel joint_model,
                     StateMatrix& F) noexcept {
  using I = StateIndex;
  const ProcessTransition transition = processTransition(x, dt, joint_model);
  F.setIdentity();
  const Mat3 identity = Mat3::Identity();
  F.block<3, 3>(I::kPosition, I::kVelocity) = dt * identity;
  F.block<3, 3>(I::kPosition, I::kAcceleration) = (0.5 * dt * dt) * identity;
  F.block<3, 3>(I::kVelocity, I::kAcceleration) = dt * identity;
  F.block<3, 3>(I::kOrientation, I::kOrientation) = transition.orientation_from_orientation;
  F.block<3, 3>(I::kOrientation, I::kAngularVelocity) = transition.orientation_from_angular_velocity;
  if (transition.joint_rates) {
    F(I::kAlpha, I::kAlphaRate) = dt;
    F(I::kBeta, I::kBetaRate) = dt;
  }
}

namespace {

// M ← F M, touching only the rows that F changes (each new row reads rows F leaves alone or rows
// not yet overwritten). On P.transpose() it is M ← M Fᵀ, running down contiguous columns.
template <typename Derived>
void applyTransitionToRows(const ProcessTransition& f, Eigen::MatrixBase<Derived>& M) noexcept {
  using I = StateIndex;
  const double dt = f.dt;
  M.template middleRows<3>(I::kPosition) += dt * M.template middleRows<3>(I::kVelocity) +
                                            (0.5 * dt * dt) * M.template middleRows<3>(I::kAcceleration);
  M.template middleRows<3>(I::kVelocity) += dt * M.template middleRows<3>(I::kAcceleration);
  Eigen::Matrix<double, 3, kStateDim> orientation;
  orientation.noalias() = f.orientation_from_orientation * M.template middleRows<3>(I::kOrientation);
  orientation.noalias() +=
      f.orientation_from_angular_velocity * M.template middleRows<3>(I::kAngularVelocity);
  M.template middleRows<3>(I::kOrientation) = orientation;
  if (f.joint_rates) {
    M.row(I::kAlpha) += dt * M.row(I::kAlphaRate);
    M.row(I::kBeta) += dt * M.row(I::kBetaRate);
  }
}

}  // namespace

void propagateCovariance(const ProcessTransition& transition, const ProcessNoise& noise,
                         StateMatrix& P) noexcept {
  // In place: P ← P Fᵀ by columns, then ← F (P Fᵀ) by rows; the lower triangle (plus Q) is
  // mirrored so that P stays exactly symmetric.
  auto P_transposed = P.transpose();
  applyTransitionToRows(transition, P_transposed);
  applyTransitionToRows(transition, P);
  addProcessNoise(noise, P);
  for (int c = 1; c < kStateDim; ++c) {
    for (int r = 0; r < c; ++r) P(r, c) = P(c, r);
  }
}

ProcessNoise processNoiseBlocks(const ProcessModelOptions& options, double dt) noexcept {
  const double dt2 = dt * dt;
  const double dt3 = dt2 * dt;
  ProcessNoise n;
  // White jerk of spectral density q through the triple integrator (p, v, a).
  const double q_jerk = options.jerk_noise * options.jerk_noise;
  n.position_position = q_jerk * dt3 * dt2 / 20.0;
  n.position_velocity = q_jerk * dt2 * dt2 / 8.0;
  n.position_acceleration = q_jerk * dt3 / 6.0;
  n.velocity_velocity = q_jerk * dt3 / 3.0;
  n.velocity_acceleration = q_jerk * dt2 / 2.0;
  n.acceleration_acceleration = q_jerk * dt;
  // White angular acceleration through the double integrator (θ, ω).
  const double q_rot = options.angular_acceleration_noise * options.angular_acceleration_noise;
  n.orientation_orientation = q_rot * dt3 / 3.0;
  n.orientation_angular_velocity = q_rot * dt2 / 2.0;
  n.angular_velocity_angular_velocity = q_rot * dt;
  if (options.joint_model == JointModel::kConstantRate) {
    const double q = options.joint_acceleration_noise * options.joint_acceleration_noise;
    n.joint_joint = q * dt3 / 3.0;
    n.joint_rate = q * dt2 / 2.0;
    n.rate_rate = q * dt;
  } else {
    n.joint_joint = options.joint_rate_noise * options.joint_rate_noise * dt;
  }
  return n;
}

void addProcessNoise(const ProcessNoise& n, StateMatrix& P) noexcept {
  using I = StateIndex;
  auto add = [&P](int row, int col, double value) {
    for (int axis = 0; axis < 3; ++axis) {
      P(row + axis, col + axis) += value;
      if (row != col) P(col + axis, row + axis) += value;
    }
  };
  add(I::kPosition, I::kPosition, n.position_position);
  add(I::kPosition, I::kVelocity, n.position_velocity);
  add(I::kPosition, I::kAcceleration, n.position_acceleration);
  add(I::kVelocity, I::kVelocity, n.velocity_velocity);
  add(I::kVelocity, I::kAcceleration, n.velocity_acceleration);
  add(I::kAcceleration, I::kAcceleration, n.acceleration_acceleration);
  add(I::kOrientation, I::kOrientation, n.orientation_orientation);
  add(I::kOrientation, I::kAngularVelocity, n.orientation_angular_velocity);
  add(I::kAngularVelocity, I::kAngularVelocity, n.angular_velocity_angular_velocity);
  for (const auto& [angle, rate] : {std::pair{I::kAlpha, I::kAlphaRate}, std::pair{I::kBeta, I::kBetaRate}}) {
    P(angle, angle) += n.joint_joint;
    P(angle, rate) += n.joint_rate;
    P(rate, angle) += n.joint_rate;
    P(rate, rate) += n.rate_rate;
  }
}

void processNoise(const ProcessModelOptions& options, double dt, StateMatrix& Q) noexcept {
  Q.setZero();
  addProcessNoise(processNoiseBlocks(options, dt), Q);
}

}  // namespace fingertrack
