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

namespace {

// Rows is the group's row count, or Eigen::Dynamic (bounded by kMaxMeasurementRows): the full
// four-marker group gets fixed-size products, every other size the bounded dynamic ones.
template <int Rows>
UpdateOutcome observedJosephUpdate(StateMatrix& P, const ObservedGroup& group, double gate,
                                   StateVector& correction) noexcept {
  constexpr int kMaxRows = Rows == Eigen::Dynamic ? kMaxMeasurementRows : Rows;
  using Jacobian = Eigen::Matrix<double, Rows, kObservedDim, 0, kMaxRows, kObservedDim>;
  using Vector = Eigen::Matrix<double, Rows, 1, 0, kMaxRows, 1>;
  using Covariance = Eigen::Matrix<double, Rows, Rows, 0, kMaxRows, kMaxRows>;
  using RowsByState = Eigen::Matrix<double, Rows, kStateDim, 0, kMaxRows, kStateDim>;
  using StateByRows = Eigen::Matrix<double, kStateDim, Rows, 0, kStateDim, kMaxRows>;

  UpdateOutcome outcome;
  const int rows = group.rows;
  const Jacobian H = group.H.topRows(rows);
  const Vector residual = group.residual.head(rows);

  // The products are small enough that Eigen's coefficient-based kernels (lazyProduct) beat its
  // blocked GEMM, which packs its operands first.
  // H P = H_o P(observed, :), and S = H P Hᵀ + R = (H P)(:, observed) H_oᵀ + R.
  const Eigen::Matrix<double, kObservedDim, kStateDim> P_observed_rows = P(kObservedStates, Eigen::all);
  RowsByState HP(rows, kStateDim);
  HP.noalias() = H.lazyProduct(P_observed_rows);
  const Jacobian HP_observed = HP(Eigen::all, kObservedStates);
  Covariance S(rows, rows);
  S.noalias() = HP_observed.lazyProduct(H.transpose());
  S.diagonal() += group.variance.head(rows);

  const Eigen::LLT<Covariance> llt(S);
  if (llt.info() != Eigen::Success) {
    outcome.chi_square = std::numeric_limits<double>::infinity();
    return outcome;
  }
  const Vector whitened = llt.matrixL().solve(residual);
  outcome.chi_square = whitened.squaredNorm();
  if (!(outcome.chi_square <= gate)) return outcome;

  // Kᵀ = S⁻¹ H P (P and S symmetric).
  const RowsByState K_transpose = llt.solve(HP);
  correction.noalias() = K_transpose.transpose() * residual;
  // (I − K H) P (I − K H)ᵀ + K R Kᵀ = A + (K R − A Hᵀ) Kᵀ with A = (I − K H) P = P − K (H P),
  // and A Hᵀ = A(:, observed) H_oᵀ.
  StateMatrix A = P;
  A.noalias() -= K_transpose.transpose().lazyProduct(HP);
  const Eigen::Matrix<double, kStateDim, kObservedDim> A_observed_cols = A(Eigen::all, kObservedStates);
  StateByRows W = K_transpose.transpose() * group.variance.head(rows).asDiagonal();
  W.noalias() -= A_observed_cols.lazyProduct(H.transpose());
  A.noalias() += W.lazyProduct(K_transpose);
  P = 0.5 * (A + A.transpose());
  outcome.accepted = true;
  return outcome;
}

}  // namespace

Eigen::Matrix<double, kObservedDim, kObservedDim> observedCovariance(const StateMatrix& P) noexcept {
  return P(kObservedStates, kObservedStates);
}

UpdateOutcome josephUpdate(StateMatrix& P, const ObservedGroup& group, double gate,
                           StateVector& correction) noexcept {
  if (group.rows == kMaxMeasurementRows) {
    return observedJosephUpdate<kMaxMeasurementRows>(P, group, gate, correction);
  }
  return observedJosephUpdate<Eigen::Dynamic>(P, group, gate, correction);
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
