#include "fingertrack/filter/ekf_update.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>

namespace fingertrack {
namespace {

using Gain = Eigen::Matrix<double, kStateDim, Eigen::Dynamic, 0, kStateDim, kMaxMeasurementRows>;

// P(s, x) = γ(s, x) / Γ(s) by its power series; converges for every x, and the chi-square
// quantiles needed here (x up to a few hundred) take at most a few thousand terms.
double regularizedLowerGamma(double s, double x) {
  if (x <= 0.0) return 0.0;
  double term = 1.0 / s;
  double sum = term;
  for (int n = 1; n < 100000; ++n) {
    term *= x / (s + n);
    sum += term;
    if (term < sum * 1e-16) break;
  }
  return std::exp(s * std::log(x) - x - std::lgamma(s)) * sum;
}

}  // namespace

MeasurementCovariance innovationCovariance(const StateMatrix& P, const MeasurementJacobian& H,
                                           const MeasurementCovariance& R) noexcept {
  MeasurementCovariance S = H * P * H.transpose();
  S += R;
  return S;
}

double mahalanobisSquared(const MeasurementVector& residual,
                          const MeasurementCovariance& S) noexcept {
  const Eigen::LLT<MeasurementCovariance> llt(S);
  if (llt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  const MeasurementVector whitened = llt.matrixL().solve(residual);
  const double value = whitened.squaredNorm();
  return std::isfinite(value) ? value : std::numeric_limits<double>::infinity();
}

UpdateOutcome josephUpdate(StateMatrix& P, const MeasurementJacobian& H,
                           const MeasurementVector& residual, const MeasurementCovariance& R,
                           double gate, StateVector& correction) noexcept {
  UpdateOutcome outcome;
  const MeasurementCovariance S = innovationCovariance(P, H, R);
  const Eigen::LLT<MeasurementCovariance> llt(S);
  if (llt.info() != Eigen::Success) {
    outcome.chi_square = std::numeric_limits<double>::infinity();
    return outcome;
  }
  const MeasurementVector whitened = llt.matrixL().solve(residual);
  outcome.chi_square = whitened.squaredNorm();
  if (!(outcome.chi_square <= gate)) return outcome;

  // K = P Hᵀ S⁻¹, solved as S Kᵀ = H P (P and S symmetric).
  const Gain K = llt.solve(H * P).transpose();
  correction = K * residual;
  StateMatrix I_KH = StateMatrix::Identity();
  I_KH.noalias() -= K * H;
  const StateMatrix P_new = I_KH * P * I_KH.transpose() + K * R * K.transpose();
  P = 0.5 * (P_new + P_new.transpose());
  outcome.accepted = true;
  return outcome;
}

double chiSquareQuantile(double probability, int dof) {
  const double s = 0.5 * dof;
  double lo = 0.0;
  double hi = dof + 10.0 * std::sqrt(2.0 * dof) + 100.0;
  for (int iteration = 0; iteration < 200; ++iteration) {
    const double mid = 0.5 * (lo + hi);
    (regularizedLowerGamma(s, 0.5 * mid) < probability ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

}  // namespace fingertrack
