#include "fingertrack/calibration/coverage.hpp"

#include <algorithm>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack::calibration {

CoverageGrid::CoverageGrid(int width_px, int height_px, int cols, int rows)
    : width_px_(width_px), height_px_(height_px), cols_(cols), rows_(rows) {
  Checks checks;
  checks.atLeast("width_px", width_px, 1).atLeast("height_px", height_px, 1);
  checks.atLeast("cols", cols, 1).atLeast("rows", rows, 1);
  throwIfInvalid("CoverageGrid", checks.take());
  counts_.assign(static_cast<std::size_t>(cols) * static_cast<std::size_t>(rows), 0);
}

void CoverageGrid::add(const Vec2& pixel) noexcept {
  // Pixel centres run from 0 to width − 1; a pixel covers ±½ around its centre.
  const double x = (pixel.x() + 0.5) / width_px_;
  const double y = (pixel.y() + 0.5) / height_px_;
  if (!(x >= 0.0 && x < 1.0 && y >= 0.0 && y < 1.0)) return;
  const auto col = static_cast<std::size_t>(x * cols_);
  const auto row = static_cast<std::size_t>(y * rows_);
  ++counts_[row * static_cast<std::size_t>(cols_) + col];
}

std::int64_t CoverageGrid::count(int col, int row) const noexcept {
  if (col < 0 || col >= cols_ || row < 0 || row >= rows_) return 0;
  return counts_[static_cast<std::size_t>(row) * static_cast<std::size_t>(cols_) + static_cast<std::size_t>(col)];
}

double CoverageGrid::coveredFraction(std::int64_t min_count) const noexcept {
  if (counts_.empty()) return 0.0;
  const auto covered = std::count_if(counts_.begin(), counts_.end(), [&](std::int64_t n) { return n >= min_count; });
  return static_cast<double>(covered) / static_cast<double>(counts_.size());
}

std::vector<std::string> CoverageGrid::text() const {
  std::vector<std::string> lines;
  for (int row = 0; row < rows_; ++row) {
    std::string line;
    for (int col = 0; col < cols_; ++col) {
      const std::int64_t n = count(col, row);
      line += n == 0 ? ' ' : n < 3 ? '.' : n < 10 ? ':' : n < 30 ? 'o' : '#';
    }
    lines.push_back(line);
  }
  return lines;
}

CoverageGrid coverageOf(std::span<const PointSample> samples, CameraIndex camera, int width_px,
                        int height_px, int cols, int rows) {
  CoverageGrid grid(width_px, height_px, cols, rows);
  for (const PointSample& sample : samples) grid.add(sample.pixel[static_cast<std::size_t>(camera)]);
  return grid;
}

std::string sideBySide(std::span<const CoverageGrid> grids, std::span<const std::string> titles) {
  std::vector<std::vector<std::string>> texts;
  std::size_t rows = 0;
  for (const CoverageGrid& grid : grids) {
    texts.push_back(grid.text());
    rows = std::max(rows, texts.back().size());
  }
  auto pad = [](std::string text, std::size_t width) {
    text.resize(width, ' ');
    return text;
  };
  std::string out;
  for (std::size_t g = 0; g < grids.size(); ++g) {
    const auto width = static_cast<std::size_t>(grids[g].cols()) + 2;
    out += pad(g < titles.size() ? titles[g] : "", width) + "  ";
  }
  out += '\n';
  for (std::size_t line = 0; line < rows + 2; ++line) {
    for (std::size_t g = 0; g < grids.size(); ++g) {
      const auto cols = static_cast<std::size_t>(grids[g].cols());
      if (line == 0 || line == rows + 1)
        out += "+" + std::string(cols, '-') + "+";
      else
        out += "|" + pad(line - 1 < texts[g].size() ? texts[g][line - 1] : "", cols) + "|";
      out += "  ";
    }
    out += '\n';
  }
  return out;
}

}  // namespace fingertrack::calibration
