#pragma once
// The one generic EKF update of the finger filter (docs/filter.md, "Update"): chi-square gate,
// Kalman gain, Joseph-form covariance update. Measurement groups are at most
// kMaxMeasurementRows rows; the matrices have that as a fixed maximum size so nothing is
// allocated on the heap.
#include <Eigen/Core>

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

/// x with P(χ²_dof ≤ x) = probability (regularised lower incomplete gamma, inverted by
/// bisection). For configuration time, not the tracking path. probability in (0, 1), dof ≥ 1.
double chiSquareQuantile(double probability, int dof);

}  // namespace fingertrack
