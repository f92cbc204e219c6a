#include "fingertrack/calibration/coverage.hpp"

#include <gtest/gtest.h>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack::calibration {
namespace {

TEST(CoverageGrid, CountsPixelsInTheirCellsFromEdgeToEdge) {
  CoverageGrid grid(1280, 1024, 8, 4);
  grid.add(Vec2(-0.5, -0.5));       // the top-left pixel's outer corner
  grid.add(Vec2(159.4, 255.4));     // still cell (0, 0)
  grid.add(Vec2(159.6, 255.6));     // cell (1, 1)
  grid.add(Vec2(1279.4, 1023.4));   // the bottom-right pixel
  grid.add(Vec2(1279.6, 10.0));     // outside: ignored
  grid.add(Vec2(std::nan(""), 10.0));
  EXPECT_EQ(grid.count(0, 0), 2);
  EXPECT_EQ(grid.count(1, 1), 1);
  EXPECT_EQ(grid.count(7, 3), 1);
  EXPECT_DOUBLE_EQ(grid.coveredFraction(), 3.0 / 32.0);
  EXPECT_DOUBLE_EQ(grid.coveredFraction(2), 1.0 / 32.0);
  EXPECT_EQ(grid.count(8, 0), 0);
}

TEST(CoverageGrid, TextShowsDensityAndGridsStandSideBySide) {
  CoverageGrid grid(100, 100, 5, 1);
  const std::array<int, 5> counts{0, 1, 5, 20, 40};
  for (int col = 0; col < 5; ++col)
    for (int i = 0; i < counts[static_cast<std::size_t>(col)]; ++i) grid.add(Vec2(col * 20 + 5, 50));
  ASSERT_EQ(grid.text().size(), 1u);
  EXPECT_EQ(grid.text()[0], " .:o#");
  const std::array<CoverageGrid, 2> grids{grid, CoverageGrid(100, 100, 3, 1)};
  const std::array<std::string, 2> titles{"left", "right"};
  EXPECT_EQ(sideBySide(grids, titles),
            "left     right  \n"
            "+-----+  +---+  \n"
            "| .:o#|  |   |  \n"
            "+-----+  +---+  \n");
}

TEST(CoverageGrid, RefusesAnEmptyGrid) {
  EXPECT_THROW(CoverageGrid(0, 10), InputError);
  EXPECT_THROW(CoverageGrid(10, 10, 0, 1), InputError);
}

TEST(CoverageGrid, CoverageOfSamplesPerCamera) {
  std::vector<PointSample> samples(2);
  samples[0].pixel = {Vec2(1, 1), Vec2(99, 99)};
  samples[1].pixel = {Vec2(2, 2), Vec2(98, 1)};
  const CoverageGrid zero = coverageOf(samples, 0, 100, 100, 2, 2);
  const CoverageGrid one = coverageOf(samples, 1, 100, 100, 2, 2);
  EXPECT_EQ(zero.count(0, 0), 2);
  EXPECT_DOUBLE_EQ(zero.coveredFraction(), 0.25);
  EXPECT_EQ(one.count(1, 1), 1);
  EXPECT_EQ(one.count(1, 0), 1);
  EXPECT_DOUBLE_EQ(one.coveredFraction(), 0.5);
}

}  // namespace
}  // namespace fingertrack::calibration
