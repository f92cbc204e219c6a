// The report: PNG plots that show the data, and advice for poor captures only.
#include "fingertrack/calibration/report.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "../support/temp_dir.hpp"
#include "fingertrack/calibration/wave_simulation.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/sim_rig.hpp"

namespace fingertrack::calibration {
namespace {

constexpr double kTiltDeg = -15.0;

struct Solved {
  SimulatedWave wave;
  SelfCalibrationResult result;
};

Solved solve(const WaveOptions& wave_options) {
  const Rig rig = tiltedCameraRig(sim::makeRig(), 1, kTiltDeg);
  Solved s{simulateWave(rig, wave_options), {}};
  SelfCalibrationOptions options;
  options.baseline_m = rig.relativePose(0, 1).translation().norm();
  s.result = selfCalibrate(s.wave.samples, options);
  return s;
}

ReportInput inputFor(const Solved& s) {
  ReportInput input;
  input.samples = s.wave.samples;
  input.width_px = 1280;
  input.height_px = 1024;
  input.result = &s.result;
  return input;
}

std::string readText(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

bool hasColour(const cv::Mat& image, int x, int y, const cv::Vec3b& colour) {
  return image.at<cv::Vec3b>(y, x) == colour;
}

const cv::Vec3b kCamera0Bar(200, 120, 40);
const cv::Vec3b kWhite(255, 255, 255);

TEST(Report, GoodCaptureWritesEveryPlotAndNoAdvice) {
  WaveOptions wave;
  wave.samples = 2000;
  wave.outlier_fraction = 0.05;
  const Solved s = solve(wave);
  const ReportInput input = inputFor(s);
  const ReportOptions options;
  EXPECT_TRUE(calibrationAdvice(input, options).empty());
  const auto dir = test::freshDir("report_good");
  writeReport(dir.string(), input, options);

  const std::string text = readText(dir / "report.txt");
  EXPECT_NE(text.find("reprojection RMS"), std::string::npos) << text;
  EXPECT_NE(text.find("advice: none"), std::string::npos) << text;

  for (const char* name : {"coverage_cam0.png", "coverage_cam1.png"}) {
    const cv::Mat image = cv::imread((dir / name).string());
    ASSERT_FALSE(image.empty()) << name;
    EXPECT_EQ(image.cols, options.plot_width_px);
    EXPECT_EQ(image.rows, 640 + 30);  // 1280 × 1024 scaled to 800 wide, plus the title
  }
  // Every inlier is drawn in its camera's colour where its pixel is.
  const cv::Mat coverage = cv::imread((dir / "coverage_cam0.png").string());
  int drawn = 0, checked = 0;
  for (std::size_t i = 0; i < s.wave.samples.size(); i += 37) {
    if (!s.result.inlier[i]) continue;
    const Vec2& p = s.wave.samples[i].pixel[0];
    const int x = static_cast<int>((p.x() + 0.5) * 800.0 / 1280.0);
    const int y = static_cast<int>((p.y() + 0.5) * 800.0 / 1280.0) + 30;
    bool found = false;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx)
        found = found || coverage.at<cv::Vec3b>(std::clamp(y + dy, 0, coverage.rows - 1), std::clamp(x + dx, 0, coverage.cols - 1)) == kCamera0Bar;
    drawn += found ? 1 : 0;
    ++checked;
  }
  EXPECT_GE(drawn, checked * 9 / 10);

  const cv::Mat histogram = cv::imread((dir / "residual_histogram.png").string());
  ASSERT_FALSE(histogram.empty());
  EXPECT_EQ(histogram.cols, options.plot_width_px);
  EXPECT_EQ(histogram.rows, options.plot_height_px);
  // The bars stand where the residuals are: the fullest bin of camera 0 has a bar, a bin past
  // every residual has none.
  const ResidualHistogram h = residualHistogram(s.result, s.wave.samples, options);
  const auto& counts = h.counts[0];
  const int fullest = static_cast<int>(std::max_element(counts.begin(), counts.end()) - counts.begin());
  EXPECT_TRUE(hasColour(histogram, h.barCentreX(fullest, 0), h.y1 - 3, kCamera0Bar));
  EXPECT_TRUE(hasColour(histogram, h.barCentreX(fullest, 0), (h.y0 + h.y1) / 2, kCamera0Bar) ||
              counts[static_cast<std::size_t>(fullest)] < 2);
  int empty_bin = -1;
  for (int b = static_cast<int>(counts.size()) - 2; b > fullest; --b)
    if (counts[static_cast<std::size_t>(b)] == 0) empty_bin = b;
  if (empty_bin >= 0) {
    EXPECT_TRUE(hasColour(histogram, h.barCentreX(empty_bin, 0), h.y1 - 3, kWhite));
  }
  // The range holds the inliers' residuals: RMS 0.07 px against a range of a few tenths.
  EXPECT_GT(h.range_px, s.result.cameras[0].rms_px);
  EXPECT_LT(h.range_px, 1.0);

  const cv::Mat map = cv::imread((dir / "accuracy_map.png").string());
  ASSERT_FALSE(map.empty());
  EXPECT_EQ(map.cols, options.plot_width_px);
  // Coloured cells (not grey, not white) fill much of the map.
  int coloured = 0;
  for (int y = 0; y < map.rows - 80; y += 4)
    for (int x = 0; x < map.cols; x += 4) {
      const cv::Vec3b c = map.at<cv::Vec3b>(y, x);
      coloured += c != cv::Vec3b(200, 200, 200) && c != kWhite ? 1 : 0;
    }
  EXPECT_GT(coloured, (map.rows - 80) * map.cols / 16 / 5);
}

TEST(Report, AccuracyMapIsTheTriangulationErrorForThePixelNoise) {
  WaveOptions wave;
  wave.samples = 1000;
  const Solved s = solve(wave);
  ReportOptions options;
  const AccuracyMap map = accuracyMap(s.result, s.wave.samples, options);
  options.pixel_noise_px = 0.2;
  const AccuracyMap doubled = accuracyMap(s.result, s.wave.samples, options);
  ASSERT_EQ(map.sigma.size(), doubled.sigma.size());
  int finite = 0;
  for (std::size_t i = 0; i < map.sigma.size(); ++i) {
    if (!std::isfinite(map.sigma[i])) continue;
    ++finite;
    EXPECT_NEAR(doubled.sigma[i], 2.0 * map.sigma[i], 1e-9);
    // About a metre from cameras with f ≈ 1100 px: 0.1 px is a tenth of a millimetre or so.
    EXPECT_GT(map.sigma[i], 2e-5);
    EXPECT_LT(map.sigma[i], 1e-3);
  }
  EXPECT_GT(finite, static_cast<int>(map.sigma.size()) / 5);
  EXPECT_FALSE(map.table_frame);
}

TEST(Report, PoorCapturesGetAdviceThatNamesTheProblem) {
  WaveOptions wave;
  wave.samples = 300;
  // A small box in the middle of the workspace: little of either image is reached.
  wave.box_min = Vec3(-0.08, -0.08, 0.12);
  wave.box_max = Vec3(0.08, 0.08, 0.22);
  const Rig rig = tiltedCameraRig(sim::makeRig(), 1, kTiltDeg);
  const SimulatedWave simulated = simulateWave(rig, wave);
  ReportInput input;
  input.samples = simulated.samples;
  input.width_px = 1280;
  input.height_px = 1024;
  // Such a capture may or may not determine the focal lengths; the advice is the same.
  SelfCalibrationResult result;
  try {
    result = selfCalibrate(simulated.samples, SelfCalibrationOptions{});
    input.result = &result;
  } catch (const InputError& error) {
    input.refusal = error.what();
  }
  std::vector<SampleBlobs> blobs(simulated.samples.size());
  for (SampleBlobs& b : blobs) b.major_axis_px = {9.0, 31.0};  // camera 1 out of focus
  input.blobs = blobs;
  const std::vector<std::string> advice = calibrationAdvice(input, ReportOptions{});
  std::string all;
  for (const std::string& a : advice) all += a + "\n";
  EXPECT_NE(all.find("Too few samples ("), std::string::npos) << all;
  EXPECT_NE(all.find("Camera 0 saw the marker in only"), std::string::npos) << all;
  EXPECT_NE(all.find("Camera 1 saw the marker in only"), std::string::npos) << all;
  EXPECT_NE(all.find("Camera 1's blobs are 31 px across"), std::string::npos) << all;
  EXPECT_EQ(all.find("Camera 0's blobs"), std::string::npos) << all;
}

TEST(Report, RefusedCaptureStillGetsCoverageAndAdvice) {
  // The converging rig: the solver refuses, the report says why and what to do.
  WaveOptions wave;
  wave.samples = 500;
  const SimulatedWave simulated = simulateWave(sim::makeRig(), wave);
  ReportInput input;
  input.samples = simulated.samples;
  input.width_px = 1280;
  input.height_px = 1024;
  try {
    selfCalibrate(simulated.samples, SelfCalibrationOptions{});
    FAIL() << "the converging rig was not refused";
  } catch (const InputError& error) {
    input.refusal = error.what();
  }
  const auto dir = test::freshDir("report_refused");
  writeReport(dir.string(), input, ReportOptions{});
  EXPECT_TRUE(std::filesystem::exists(dir / "coverage_cam0.png"));
  EXPECT_TRUE(std::filesystem::exists(dir / "coverage_cam1.png"));
  EXPECT_FALSE(std::filesystem::exists(dir / "residual_histogram.png"));
  const std::string text = readText(dir / "report.txt");
  EXPECT_NE(text.find("calibration refused"), std::string::npos) << text;
  EXPECT_NE(text.find("Too few samples"), std::string::npos) << text;
}

TEST(Report, UnwritableDirectoryIsAnInputError) {
  WaveOptions wave;
  wave.samples = 1500;
  const Solved s = solve(wave);
  const auto dir = test::freshDir("report_blocked");
  std::ofstream(dir / "file") << "x";
  EXPECT_THROW(writeReport((dir / "file").string(), inputFor(s), ReportOptions{}), InputError);
}

}  // namespace
}  // namespace fingertrack::calibration
