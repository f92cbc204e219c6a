#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/replay_writer.hpp"

namespace fingertrack::sim {
namespace {

std::vector<std::string> readLines(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

size_t fieldCount(const std::string& line) {
  return static_cast<size_t>(std::count(line.begin(), line.end(), ',')) + 1;
}

TEST(ReplayWriter, WritesReadableImagesCsvCalibrationAndGlove) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("ft_sim_replay_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  ScenarioSpec spec = scenarioByName("clutter20");
  spec.frames = 10;
  const Rig rig = makeRig();
  Simulator sim(rig, GloveModel{}, spec);
  writeReplay(dir.string(), sim, 4, 3);

  std::vector<Image> images;
  FrameTruth truth;
  sim.render(5, images, truth);
  const cv::Mat left = cv::imread((dir / "left" / "000005.png").string(), cv::IMREAD_UNCHANGED);
  const cv::Mat right = cv::imread((dir / "right" / "000005.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(left.empty());
  ASSERT_FALSE(right.empty());
  EXPECT_EQ(left.type(), CV_8UC1);
  EXPECT_EQ(left.cols, 1280);
  EXPECT_EQ(left.rows, 1024);
  EXPECT_TRUE(std::equal(images[0].pixels.begin(), images[0].pixels.end(), left.data));
  EXPECT_TRUE(std::equal(images[1].pixels.begin(), images[1].pixels.end(), right.data));
  EXPECT_FALSE(fs::exists(dir / "left" / "000003.png"));

  const std::vector<std::string> frames = readLines(dir / "frames.csv");
  ASSERT_EQ(frames.size(), 4u);
  EXPECT_EQ(frames[0], "index,t_ns");
  EXPECT_EQ(frames[2], "5," + std::to_string(truth.t_ns));

  const std::vector<std::string> truth_lines = readLines(dir / "truth.csv");
  ASSERT_EQ(truth_lines.size(), 4u);
  EXPECT_EQ(truth_lines[0], truthCsvHeader(2));
  EXPECT_EQ(truth_lines[2], truthCsvLine(truth));
  for (const std::string& line : truth_lines) EXPECT_EQ(fieldCount(line), fieldCount(truth_lines[0]));
  std::stringstream fields(truth_lines[2]);
  std::string index, t_ns, p0x;
  std::getline(fields, index, ',');
  std::getline(fields, t_ns, ',');
  std::getline(fields, p0x, ',');
  EXPECT_EQ(std::stoi(index), 5);
  EXPECT_NEAR(std::stod(p0x), truth.markers[0].x(), 1e-8);

  const Rig loaded = loadStereoCalibration((dir / "calibration.yaml").string());
  ASSERT_EQ(loaded.cameraCount(), 2);
  for (int c = 0; c < 2; ++c) {
    const auto expected = rig.project(c, truth.markers[3]);
    const auto actual = loaded.project(c, truth.markers[3]);
    ASSERT_TRUE(expected && actual);
    EXPECT_NEAR((*expected - *actual).norm(), 0.0, 1e-4);
  }
  const GloveModel glove = loadGlove((dir / "glove.yaml").string());
  EXPECT_NEAR(glove.ball_diameter, GloveModel{}.ball_diameter, 1e-9);
  fs::remove_all(dir);
}

TEST(ReplayWriter, RejectsARangeOutsideTheScenario) {
  ScenarioSpec spec = scenarioByName("static");
  spec.frames = 5;
  Simulator sim(makeRig(), GloveModel{}, spec);
  EXPECT_THROW(writeReplay("/tmp/unused", sim, 3, 5), InputError);
  EXPECT_THROW(writeReplay("/tmp/unused", sim, -1, 1), InputError);
}

}  // namespace
}  // namespace fingertrack::sim
