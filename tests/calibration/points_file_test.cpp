#include "fingertrack/calibration/points_file.hpp"

#include <fstream>

#include <gtest/gtest.h>

#include "../support/temp_dir.hpp"
#include "fingertrack/core/input_error.hpp"

namespace fingertrack::calibration {
namespace {

std::string writeText(const std::string& name, const std::string& text) {
  const std::string path = (test::freshDir(name) / "points.csv").string();
  std::ofstream(path) << text;
  return path;
}

/// The InputError's key for `text`, or "accepted".
std::string rejectionKey(const std::string& name, const std::string& text) {
  try {
    readPointsFile(writeText(name, text));
  } catch (const InputError& error) {
    return error.key() + " | " + error.rule();
  }
  return "accepted";
}

TEST(PointsFile, RoundTripsSamples) {
  const std::vector<PointSample> samples{{0, {Vec2(1.25, 2.5), Vec2(1279.0, 1023.0)}},
                                         {10'000'000, {Vec2(640.123456, 511.5), Vec2(0.0, 0.5)}}};
  const std::string path = (test::freshDir("points_roundtrip") / "points.csv").string();
  writePointsFile(path, samples);
  const auto read = readPointsFile(path);
  ASSERT_EQ(read.size(), samples.size());
  for (size_t i = 0; i < samples.size(); ++i) {
    EXPECT_EQ(read[i].t_ns, samples[i].t_ns);
    for (size_t c = 0; c < 2; ++c) EXPECT_LT((read[i].pixel[c] - samples[i].pixel[c]).norm(), 1e-6);
  }
}

TEST(PointsFile, AcceptsCrLfAndBlankLines) {
  const auto samples = readPointsFile(writeText("points_crlf", "t_ns,u0,v0,u1,v1\r\n5,1,2,3,4\r\n\r\n"));
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_EQ(samples[0].pixel[1], Vec2(3, 4));
}

TEST(PointsFile, RejectsBadLinesNamingTheLine) {
  EXPECT_EQ(rejectionKey("points_header", "t,u0,v0,u1,v1\n1,2,3,4,5\n").substr(0, 9), "line 1 | ");
  EXPECT_EQ(rejectionKey("points_empty", "").substr(0, 6), "line 1");
  EXPECT_EQ(rejectionKey("points_fields", "t_ns,u0,v0,u1,v1\n1,2,3,4,5\n1,2,3,4\n"),
            "line 3 | must have 5 comma-separated fields");
  EXPECT_EQ(rejectionKey("points_time", "t_ns,u0,v0,u1,v1\n1.5,2,3,4,5\n"),
            "line 2 | t_ns must be an integer (nanoseconds)");
  EXPECT_EQ(rejectionKey("points_pixel", "t_ns,u0,v0,u1,v1\n1,2,3,x,5\n"),
            "line 2 | pixel coordinates must be finite numbers");
  EXPECT_EQ(rejectionKey("points_nan", "t_ns,u0,v0,u1,v1\n1,2,3,4,nan\n"),
            "line 2 | pixel coordinates must be finite numbers");
  try {
    readPointsFile("/nonexistent/points.csv");
    FAIL() << "a missing file was read";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), "/nonexistent/points.csv");
  }
}

TEST(PointsFile, ErrorMessageIsOneLineWithFileLineAndText) {
  const std::string path = writeText("points_message", "t_ns,u0,v0,u1,v1\n7,1,2,3\n");
  try {
    readPointsFile(path);
    FAIL() << "accepted";
  } catch (const InputError& error) {
    EXPECT_EQ(std::string(error.what()), path + ": line 2 = 7,1,2,3: must have 5 comma-separated fields");
  }
}

}  // namespace
}  // namespace fingertrack::calibration
