#include "fingertrack/filter/process_model.hpp"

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
// not yet overwritten).
void applyTransitionToRows(const ProcessTransition& f, StateMatrix& M) noexcept {
  using I = StateIndex;
  const double dt = f.dt;
  M.middleRows<3>(I::kPosition) +=
      dt * M.middleRows<3>(I::kVelocity) + (0.5 * dt * dt) * M.middleRows<3>(I::kAcceleration);
  M.middleRows<3>(I::kVelocity) += dt * M.middleRows<3>(I::kAcceleration);
  Eigen::Matrix<double, 3, kStateDim> orientation;
  orientation.noalias() = f.orientation_from_orientation * M.middleRows<3>(I::kOrientation);
  orientation.noalias() += f.orientation_from_angular_velocity * M.middleRows<3>(I::kAngularVelocity);
  M.middleRows<3>(I::kOrientation) = orientation;
  if (f.joint_rates) {
    M.row(I::kAlpha) += dt * M.row(I::kAlphaRate);
    M.row(I::kBeta) += dt * M.row(I::kBetaRate);
  }
}

}  // namespace

void propagateCovariance(const ProcessTransition& transition, const StateMatrix& Q,
                         StateMatrix& P) noexcept {
  // F P Fᵀ = F (F P)ᵀ for a symmetric P.
  StateMatrix M = P;
  applyTransitionToRows(transition, M);
  M.transposeInPlace();
  applyTransitionToRows(transition, M);
  M += Q;
  P = 0.5 * (M + M.transpose());
}

void processNoise(const ProcessModelOptions& options, double dt, StateMatrix& Q) noexcept {
  using I = StateIndex;
  Q.setZero();
  const double dt2 = dt * dt;
  const double dt3 = dt2 * dt;
  const Mat3 identity = Mat3::Identity();

  // White jerk of spectral density q through the triple integrator (p, v, a).
  const double q_jerk = options.jerk_noise * options.jerk_noise;
  const double pp = q_jerk * dt3 * dt2 / 20.0, pv = q_jerk * dt2 * dt2 / 8.0,
               pa = q_jerk * dt3 / 6.0, vv = q_jerk * dt3 / 3.0, va = q_jerk * dt2 / 2.0,
               aa = q_jerk * dt;
  Q.block<3, 3>(I::kPosition, I::kPosition) = pp * identity;
  Q.block<3, 3>(I::kPosition, I::kVelocity) = pv * identity;
  Q.block<3, 3>(I::kPosition, I::kAcceleration) = pa * identity;
  Q.block<3, 3>(I::kVelocity, I::kVelocity) = vv * identity;
  Q.block<3, 3>(I::kVelocity, I::kAcceleration) = va * identity;
  Q.block<3, 3>(I::kAcceleration, I::kAcceleration) = aa * identity;

  // White angular acceleration through the double integrator (θ, ω).
  const double q_rot = options.angular_acceleration_noise * options.angular_acceleration_noise;
  Q.block<3, 3>(I::kOrientation, I::kOrientation) = (q_rot * dt3 / 3.0) * identity;
  Q.block<3, 3>(I::kOrientation, I::kAngularVelocity) = (q_rot * dt2 / 2.0) * identity;
  Q.block<3, 3>(I::kAngularVelocity, I::kAngularVelocity) = (q_rot * dt) * identity;

  if (options.joint_model == JointModel::kConstantRate) {
    const double q = options.joint_acceleration_noise * options.joint_acceleration_noise;
    for (const auto& [angle, rate] : {std::pair{I::kAlpha, I::kAlphaRate}, std::pair{I::kBeta, I::kBetaRate}}) {
      Q(angle, angle) = q * dt3 / 3.0;
      Q(angle, rate) = q * dt2 / 2.0;
      Q(rate, rate) = q * dt;
    }
  } else {
    const double q = options.joint_rate_noise * options.joint_rate_noise;
    Q(I::kAlpha, I::kAlpha) = q * dt;
    Q(I::kBeta, I::kBeta) = q * dt;
  }
  for (int row = 0; row < kStateDim; ++row) {
    for (int col = row + 1; col < kStateDim; ++col) Q(col, row) = Q(row, col);
  }
}

}  // namespace fingertrack
