#pragma once
// The one generic EKF update of the finger filter (docs/filter.md, "Update"): chi-square gate,
// Kalman gain, Joseph-form covariance update. Measurement groups are at most
// kMaxMeasurementRows rows; the matrices have that as a fixed maximum size so nothing is
// allocated on the heap.
#include <Eigen/Core>
#include <array>

#include "fingertrack/filter/state.hpp"

namespace fingertrack {

inline constexpr int kMaxMeasurementRows = 12;

using MeasurementVector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kMaxMeasurementRows, 1>;
using MeasurementJacobian =
    Eigen::Matrix<double, Eigen::Dynamic, kStateDim, 0, kMaxMeasurementRows, kStateDim>;
using MeasurementCovariance = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0,
                                            kMaxMeasurementRows, kMaxMeasurementRows>;

/// Innovation covariance S = H P Hᵀ + R.
MeasurementCovariance innovationCovariance(const StateMatrix& P, const MeasurementJacobian& H,
                                           const MeasurementCovariance& R) noexcept;

/// rᵀ S⁻¹ r; +∞ when S is not positive definite (so a gate rejects it).
double mahalanobisSquared(const MeasurementVector& residual,
                          const MeasurementCovariance& S) noexcept;

struct UpdateOutcome {
  bool accepted = false;
  /// rᵀ S⁻¹ r of the group.
  double chi_square = 0.0;
};

/// Gates the group with `gate` (a chi-square value for residual.size() degrees of freedom;
/// +∞ disables it) and, if it passes, writes the correction δx = K r and replaces P by
/// (I − K H) P (I − K H)ᵀ + K R Kᵀ, symmetrised. P and correction are untouched on rejection.
UpdateOutcome josephUpdate(StateMatrix& P, const MeasurementJacobian& H,
                           const MeasurementVector& residual, const MeasurementCovariance& R,
                           double gate, StateVector& correction) noexcept;

/// The error-state entries every measurement model of the filter depends on (p, δθ, α, β): the
/// markers, the pixels and the joint constraint all have H = 0 in the other 11 columns
/// (jacobian_test checks it), so their update only needs these columns of H.
inline constexpr int kObservedDim = 8;
inline constexpr std::array<int, kObservedDim> kObservedStates{
    StateIndex::kPosition,        StateIndex::kPosition + 1,    StateIndex::kPosition + 2,
    StateIndex::kOrientation,     StateIndex::kOrientation + 1, StateIndex::kOrientation + 2,
    StateIndex::kAlpha,           StateIndex::kBeta};

/// A measurement group with uncorrelated rows, H stored by its kObservedStates columns only. The
/// first `rows` rows are the measurements; the others stay H = 0, r = 0, σ² = 1, rows that change
/// nothing, so that the update always runs at the fixed size. Storage is fixed so that assembling
/// a group never allocates.
struct ObservedGroup {
  int rows = 0;
  Eigen::Matrix<double, kMaxMeasurementRows, kObservedDim> H =
      Eigen::Matrix<double, kMaxMeasurementRows, kObservedDim>::Zero();
  Eigen::Matrix<double, kMaxMeasurementRows, 1> residual =
      Eigen::Matrix<double, kMaxMeasurementRows, 1>::Zero();
  /// Diagonal of R: the noise the gain is designed for.
  Eigen::Matrix<double, kMaxMeasurementRows, 1> variance =
      Eigen::Matrix<double, kMaxMeasurementRows, 1>::Ones();
  /// Diagonal of the noise the measurements actually have (docs/filter.md, "Reported
  /// covariance"); only the reported covariance uses it.
  Eigen::Matrix<double, kMaxMeasurementRows, 1> reported_variance =
      Eigen::Matrix<double, kMaxMeasurementRows, 1>::Ones();

  /// Appends Rows rows with Jacobian H_full (zero outside kObservedStates), residual, σ² of the
  /// design and the actual σ² (the design's unless given). False (nothing added) when the
  /// capacity is exhausted.
  template <int Rows>
  bool add(const Eigen::Matrix<double, Rows, kStateDim>& H_full,
           const Eigen::Matrix<double, Rows, 1>& row_residual, double row_variance,
           double row_reported_variance = -1.0) noexcept {
    if (rows + Rows > kMaxMeasurementRows) return false;
    H.template middleRows<Rows>(rows) = H_full(Eigen::all, kObservedStates);
    residual.template segment<Rows>(rows) = row_residual;
    variance.template segment<Rows>(rows).setConstant(row_variance);
    reported_variance.template segment<Rows>(rows).setConstant(
        row_reported_variance > 0.0 ? row_reported_variance : row_variance);
    rows += Rows;
    return true;
  }
};

/// P restricted to kObservedStates (rows and columns).
Eigen::Matrix<double, kObservedDim, kObservedDim> observedCovariance(const StateMatrix& P) noexcept;

/// josephUpdate for an ObservedGroup: the same gate, gain and Joseph form, equal up to rounding,
/// computed as a rank-8 correction of P through its observed columns (docs/filter.md, "Update"),
/// with fixed-size matrices only. P comes out exactly symmetric.
///
/// With `reported` given, the gain K computed from P is also applied to it in Joseph form with
/// the group's reported_variance: reported ← (I − K H) reported (I − K H)ᵀ + K R_actual Kᵀ, the
/// error covariance of this (deliberately conservative) gain under the actual noise.
UpdateOutcome josephUpdate(StateMatrix& P, const ObservedGroup& group, double gate,
                           StateVector& correction, StateMatrix* reported = nullptr) noexcept;

/// Whether a Cholesky factorisation of P succeeds (false for NaN entries too).
bool positiveDefinite(const StateMatrix& P) noexcept;

/// x with P(χ²_dof ≤ x) = probability (regularised lower incomplete gamma, inverted by
/// bisection). For configuration time, not the tracking path. probability in (0, 1), dof ≥ 1.
double chiSquareQuantile(double probability, int dof);

}  // namespace fingertrack
