#pragma once
// How much of an image a wand capture has covered: a coarse grid of sample counts per cell. The
// capture shows it live as characters, the report draws it and advises when too little of an
// image was reached (distortion and focal length are measured at the borders).
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "fingertrack/calibration/points_file.hpp"
#include "fingertrack/core/types.hpp"

namespace fingertrack::calibration {

class CoverageGrid {
 public:
  static constexpr int kDefaultCols = 16;
  static constexpr int kDefaultRows = 10;

  CoverageGrid() = default;
  /// An image of width × height pixels split into cols × rows cells (all ≥ 1; else InputError).
  CoverageGrid(int width_px, int height_px, int cols = kDefaultCols, int rows = kDefaultRows);

  /// Counts the pixel in its cell; pixels outside the image are ignored. No allocation.
  void add(const Vec2& pixel) noexcept;
  int cols() const noexcept { return cols_; }
  int rows() const noexcept { return rows_; }
  std::int64_t count(int col, int row) const noexcept;
  /// Share of cells holding at least min_count samples, 0..1.
  double coveredFraction(std::int64_t min_count = 1) const noexcept;
  /// One string per row: ' ' empty, '.' 1–2 samples, ':' 3–9, 'o' 10–29, '#' 30 and more.
  std::vector<std::string> text() const;

 private:
  int width_px_ = 0, height_px_ = 0, cols_ = 0, rows_ = 0;
  std::vector<std::int64_t> counts_;
};

/// The coverage of camera `camera` (0 or 1) by the samples' pixels.
CoverageGrid coverageOf(std::span<const PointSample> samples, CameraIndex camera, int width_px,
                        int height_px, int cols = CoverageGrid::kDefaultCols,
                        int rows = CoverageGrid::kDefaultRows);

/// Grids side by side under a title per grid, framed, for the terminal.
std::string sideBySide(std::span<const CoverageGrid> grids, std::span<const std::string> titles);

}  // namespace fingertrack::calibration
