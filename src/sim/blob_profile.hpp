#pragma once
// Radial profile of a uniform disc of radius R convolved with an isotropic Gaussian of sigma σ,
// tabulated once per σ (the integral is too slow to evaluate per blob and frame).
#include <memory>
#include <vector>

namespace fingertrack::sim {

struct BlobProfileTable {
  double sigma_px = 0.0;
  double radius_step_px = 0.125;
  double distance_step_px = 1.0 / 16.0;
  double max_radius_px = 16.0;
  int columns = 0;
  /// rows × columns, row = disc radius, column = distance from the disc centre.
  std::vector<float> values;

  /// Profile value in [0, 1] at distance `distance_px` from the centre of a disc of radius
  /// `radius_px`. Beyond the table it falls back to the straight-edge approximation.
  double operator()(double radius_px, double distance_px) const;
  /// Distance beyond which the profile is negligible (< 1e-4).
  double support(double radius_px) const { return radius_px + 4.0 * sigma_px; }
};

/// Shared, lazily built table for `sigma_px` (thread-safe).
std::shared_ptr<const BlobProfileTable> blobProfileTable(double sigma_px);

/// The exact profile by quadrature (what the table holds).
double discGaussianProfile(double radius_px, double sigma_px, double distance_px);

}  // namespace fingertrack::sim
