#include "fingertrack/filter/ekf_update.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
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

using ObservedMatrix = Eigen::Matrix<double, kObservedDim, kObservedDim>;
using ObservedColumns = Eigen::Matrix<double, kStateDim, kObservedDim>;
using GroupJacobian = Eigen::Matrix<double, kMaxMeasurementRows, kObservedDim>;
using GroupCovariance = Eigen::Matrix<double, kMaxMeasurementRows, kMaxMeasurementRows>;
using GroupVector = Eigen::Matrix<double, kMaxMeasurementRows, 1>;

// A = L Lᵀ in place, written into the lower triangle (the strict upper one is left as it was),
// right-looking so that every inner loop runs down a column. False when A is not positive
// definite, a NaN anywhere in the lower triangle included (it reaches a pivot).
template <int N>
bool choleskyInPlace(Eigen::Matrix<double, N, N>& A) noexcept {
  for (int j = 0; j < N; ++j) {
    const double pivot = A(j, j);
    if (!(pivot > 0.0)) return false;
    const double l = std::sqrt(pivot);
    A(j, j) = l;
    const double inverse = 1.0 / l;
    for (int i = j + 1; i < N; ++i) A(i, j) *= inverse;
    for (int c = j + 1; c < N; ++c) {
      const double factor = A(c, j);
      for (int i = c; i < N; ++i) A(i, c) -= A(i, j) * factor;
    }
  }
  return true;
}

// Bᵀ ← (L⁻¹ B)ᵀ and then (L⁻ᵀ B)ᵀ for the lower Cholesky factor L, with B held transposed so
// that each step is a fixed-size operation on a whole column of Bᵀ (one row of B).
template <int N, int Cols>
void solveLowerRight(const Eigen::Matrix<double, N, N>& L,
                     Eigen::Matrix<double, Cols, N>& B_transposed) noexcept {
  for (int k = 0; k < N; ++k) {
    B_transposed.col(k) /= L(k, k);
    for (int i = k + 1; i < N; ++i) B_transposed.col(i) -= L(i, k) * B_transposed.col(k);
  }
}

template <int N, int Cols>
void solveLowerTransposedRight(const Eigen::Matrix<double, N, N>& L,
                               Eigen::Matrix<double, Cols, N>& B_transposed) noexcept {
  for (int k = N - 1; k >= 0; --k) {
    for (int i = k + 1; i < N; ++i) B_transposed.col(k) -= L(i, k) * B_transposed.col(i);
    B_transposed.col(k) /= L(k, k);
  }
}

// The lower triangle of P += A Bᵀ (A, B: 19×8), in fixed-size panels of kPanel columns from
// column First on, each starting at its diagonal: 60 % of the dense product's work.
template <int First>
void addLowerProduct(const ObservedColumns& A, const ObservedColumns& B, StateMatrix& P) noexcept {
  constexpr int kPanel = 4;
  constexpr int kCols = std::min(kPanel, kStateDim - First);
  constexpr int kRows = kStateDim - First;
  P.template block<kRows, kCols>(First, First).noalias() +=
      A.template middleRows<kRows>(First).lazyProduct(B.template middleRows<kCols>(First).transpose());
  if constexpr (First + kCols < kStateDim) addLowerProduct<First + kCols>(A, B, P);
}

// Whether the Cholesky factorisation of P succeeds, from column First on (P holds the trailing
// Schur complements as it goes), by panels of kPanel columns so that every size is known at
// compile time: the panel's diagonal block by choleskyInPlace, the rows below it by a triangular
// solve, then the trailing matrix minus their outer product.
template <int First>
bool choleskySucceeds(StateMatrix& P) noexcept {
  constexpr int kPanel = 4;
  constexpr int kCols = std::min(kPanel, kStateDim - First);
  constexpr int kRest = kStateDim - First - kCols;
  Eigen::Matrix<double, kCols, kCols> diagonal = P.template block<kCols, kCols>(First, First);
  if (!choleskyInPlace(diagonal)) return false;
  if constexpr (kRest > 0) {
    // The factor's rows below the block: X = A L⁻ᵀ.
    Eigen::Matrix<double, kRest, kCols> below = P.template block<kRest, kCols>(First + kCols, First);
    solveLowerRight<kCols, kRest>(diagonal, below);
    P.template block<kRest, kRest>(First + kCols, First + kCols).noalias() -=
        below.lazyProduct(below.transpose());
    return choleskySucceeds<First + kCols>(P);
  }
  return true;
}

// Copies the lower triangle onto the upper one: P is exactly symmetric afterwards.
void mirrorLower(StateMatrix& P) noexcept {
  for (int c = 1; c < kStateDim; ++c) {
    for (int r = 0; r < c; ++r) P(r, c) = P(c, r);
  }
}

}  // namespace

Eigen::Matrix<double, kObservedDim, kObservedDim> observedCovariance(const StateMatrix& P) noexcept {
  return P(kObservedStates, kObservedStates);
}

bool positiveDefinite(const StateMatrix& P) noexcept {
  StateMatrix factor = P;
  return choleskySucceeds<0>(factor);
}

UpdateOutcome josephUpdate(StateMatrix& P, const ObservedGroup& group, double gate,
                           StateVector& correction, StateMatrix* reported) noexcept {
  // Every group runs at the full kMaxMeasurementRows: the rows past group.rows are H = 0, r = 0,
  // σ² = 1, which add a unit block to S that is uncoupled from the real rows and contributes
  // exact zeros to χ², the gain and the covariance (one fixed-size code path, fully unrolled).
  UpdateOutcome outcome;
  const GroupJacobian& H = group.H;
  const ObservedMatrix P_oo = P(kObservedStates, kObservedStates);

  // S = H P Hᵀ + R = H_o P_oo H_oᵀ + R (H is zero outside the observed columns).
  GroupCovariance L;
  const GroupJacobian HP = H.lazyProduct(P_oo);
  L.noalias() = HP.lazyProduct(H.transpose());
  L.diagonal() += group.variance;
  if (!choleskyInPlace(L)) {
    outcome.chi_square = std::numeric_limits<double>::infinity();
    return outcome;
  }
  Eigen::Matrix<double, 1, kMaxMeasurementRows> whitened = group.residual.transpose();
  solveLowerRight(L, whitened);
  outcome.chi_square = whitened.squaredNorm();
  if (!(outcome.chi_square <= gate)) return outcome;

  // With U = P(:, observed) and N = S⁻¹ H_o the gain is K = P Hᵀ S⁻¹ = U Nᵀ, and K H = U G with
  // G = Nᵀ H_o (8×8) acting on the observed columns only. The Joseph form for this K,
  //   (I − K H) P (I − K H)ᵀ + K R Kᵀ = P − U G Uᵀ − U Gᵀ Uᵀ + U G P_oo Gᵀ Uᵀ + U Nᵀ R N Uᵀ,
  // is therefore P + U C Uᵀ with C = G P_oo Gᵀ − G − Gᵀ + Nᵀ R N, computed term by term for the K
  // actually used, so it keeps the Joseph form's first-order insensitivity to errors in K.
  Eigen::Matrix<double, kObservedDim, kMaxMeasurementRows> N_transposed = H.transpose();
  solveLowerRight(L, N_transposed);
  solveLowerTransposedRight(L, N_transposed);
  const ObservedColumns U = P(Eigen::all, kObservedStates);
  const Eigen::Matrix<double, kObservedDim, 1> observed_correction =
      N_transposed.lazyProduct(group.residual);
  correction.noalias() = U.lazyProduct(observed_correction);
  const ObservedMatrix G = N_transposed.lazyProduct(H);
  const ObservedMatrix GP = G.lazyProduct(P_oo);
  ObservedMatrix C = GP.lazyProduct(G.transpose());
  C -= G + G.transpose();
  const Eigen::Matrix<double, kObservedDim, kMaxMeasurementRows> NR =
      N_transposed * group.variance.asDiagonal();
  C.noalias() += NR.lazyProduct(N_transposed.transpose());
  addLowerProduct<0>(U.lazyProduct(C).eval(), U, P);
  mirrorLower(P);
  if (reported) {
    // The same K = U Nᵀ (K H = U G) on the reported covariance A with V = A(:, observed):
    //   (I − K H) A (I − K H)ᵀ + K R_a Kᵀ = A + U C_a Uᵀ − W Uᵀ − U Wᵀ,
    //   W = V Gᵀ,  C_a = G A_oo Gᵀ + Nᵀ R_a N.
    StateMatrix& A = *reported;
    const ObservedMatrix A_oo = A(kObservedStates, kObservedStates);
    const ObservedColumns V = A(Eigen::all, kObservedStates);
    const ObservedColumns W = V.lazyProduct(G.transpose());
    ObservedMatrix C_a = G.lazyProduct(A_oo).lazyProduct(G.transpose());
    const Eigen::Matrix<double, kObservedDim, kMaxMeasurementRows> NR_a =
        N_transposed * group.reported_variance.asDiagonal();
    C_a.noalias() += NR_a.lazyProduct(N_transposed.transpose());
    addLowerProduct<0>((U.lazyProduct(C_a) - W).eval(), U, A);
    addLowerProduct<0>((-U).eval(), W, A);
    mirrorLower(A);
  }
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
