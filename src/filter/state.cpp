#include "fingertrack/filter/state.hpp"

#include <cmath>

namespace fingertrack {
namespace so3 {
namespace {

// Below this angle the closed forms lose precision to cancellation; their Taylor series are
// exact to double precision there.
constexpr double kSmallAngle = 1e-5;

}  // namespace

Mat3 exp(const Vec3& phi) { return expQuat(phi).toRotationMatrix(); }

Quat expQuat(const Vec3& phi) {
  const double angle = phi.norm();
  if (angle < kSmallAngle) {
    const Vec3 half = 0.5 * phi;
    return Quat(1.0, half.x(), half.y(), half.z()).normalized();
  }
  return Quat(Eigen::AngleAxisd(angle, phi / angle));
}

Vec3 log(const Mat3& rotation) {
  const Eigen::AngleAxisd angle_axis(rotation);
  return angle_axis.angle() * angle_axis.axis();
}

Mat3 rightJacobian(const Vec3& phi) {
  const double angle = phi.norm();
  const Mat3 s = skew(phi);
  if (angle < kSmallAngle) return Mat3::Identity() - 0.5 * s + (1.0 / 6.0) * s * s;
  const double angle2 = angle * angle;
  return Mat3::Identity() - (1.0 - std::cos(angle)) / angle2 * s +
         (angle - std::sin(angle)) / (angle2 * angle) * s * s;
}

}  // namespace so3

bool FilterState::allFinite() const {
  return position.allFinite() && velocity.allFinite() && acceleration.allFinite() &&
         orientation.coeffs().allFinite() && angular_velocity.allFinite() && std::isfinite(alpha) &&
         std::isfinite(beta) && std::isfinite(alpha_rate) && std::isfinite(beta_rate);
}

FilterState boxplus(const FilterState& x, const StateVector& delta) {
  using I = StateIndex;
  FilterState y = x;
  y.position += delta.segment<3>(I::kPosition);
  y.velocity += delta.segment<3>(I::kVelocity);
  y.acceleration += delta.segment<3>(I::kAcceleration);
  y.orientation = (x.orientation * so3::expQuat(delta.segment<3>(I::kOrientation))).normalized();
  y.angular_velocity += delta.segment<3>(I::kAngularVelocity);
  y.alpha += delta(I::kAlpha);
  y.beta += delta(I::kBeta);
  y.alpha_rate += delta(I::kAlphaRate);
  y.beta_rate += delta(I::kBetaRate);
  return y;
}

StateVector boxminus(const FilterState& a, const FilterState& b) {
  using I = StateIndex;
  StateVector d;
  d.segment<3>(I::kPosition) = a.position - b.position;
  d.segment<3>(I::kVelocity) = a.velocity - b.velocity;
  d.segment<3>(I::kAcceleration) = a.acceleration - b.acceleration;
  d.segment<3>(I::kOrientation) =
      so3::log((b.orientation.conjugate() * a.orientation).toRotationMatrix());
  d.segment<3>(I::kAngularVelocity) = a.angular_velocity - b.angular_velocity;
  d(I::kAlpha) = a.alpha - b.alpha;
  d(I::kBeta) = a.beta - b.beta;
  d(I::kAlphaRate) = a.alpha_rate - b.alpha_rate;
  d(I::kBetaRate) = a.beta_rate - b.beta_rate;
  return d;
}

ChainPose chainPose(const FilterState& x) {
  ChainPose pose;
  pose.T_world_base.linear() = x.orientation.toRotationMatrix();
  pose.T_world_base.translation() = x.position;
  pose.alpha = x.alpha;
  pose.beta = x.beta;
  return pose;
}

FilterState stateAtRest(const ChainPose& pose) {
  FilterState x;
  x.position = pose.T_world_base.translation();
  x.orientation = Quat(pose.T_world_base.linear()).normalized();
  x.alpha = pose.alpha;
  x.beta = pose.beta;
  return x;
}

}  // namespace fingertrack
