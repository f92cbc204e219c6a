#include "fingertrack/camera/rig.hpp"

#include <filesystem>
#include <fstream>
#include <regex>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack {
namespace {

Pose3 lookAt(const Vec3& eye, const Vec3& target) {
  const Vec3 z = (target - eye).normalized();
  const Vec3 x = z.cross(Vec3::UnitZ()).normalized();
  Pose3 pose = Pose3::Identity();
  pose.linear() << x, z.cross(x), z;
  pose.translation() = eye;
  return pose;
}

Rig testRig() {
  CameraIntrinsics in;
  in.distortion = {-0.1, 0.02, 0, 0, 0};
  return Rig({RigCamera{CameraModel(in), lookAt(Vec3(-0.6, -0.6, 0.8), Vec3::Zero())},
              RigCamera{CameraModel(in), lookAt(Vec3(0.6, -0.6, 0.8), Vec3::Zero())}});
}

std::string tempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("ft_rig_" + name + ".yaml")).string();
}

TEST(Rig, EssentialMatrixAnnihilatesCorrespondences) {
  const Rig rig = testRig();
  const Mat3 e = rig.essential(0, 1);
  for (const Vec3& p : {Vec3(0, 0, 0), Vec3(0.1, -0.2, 0.05), Vec3(-0.3, 0.1, 0.3)}) {
    const Vec2 n0 = rig.camera(0).model.pixelToNormalized(*rig.project(0, p));
    const Vec2 n1 = rig.camera(1).model.pixelToNormalized(*rig.project(1, p));
    EXPECT_NEAR(n1.homogeneous().dot(e * n0.homogeneous()), 0.0, 1e-12);
  }
}

TEST(Rig, WorldJacobianMatchesNumericDifferences) {
  const Rig rig = testRig();
  const Vec3 p(0.05, 0.1, 0.12);
  Mat23 analytic;
  ASSERT_TRUE(rig.project(1, p, &analytic));
  for (int axis = 0; axis < 3; ++axis) {
    Vec3 plus = p, minus = p;
    plus[axis] += 1e-6;
    minus[axis] -= 1e-6;
    const Vec2 numeric = (*rig.project(1, plus) - *rig.project(1, minus)) / 2e-6;
    EXPECT_LT((analytic.col(axis) - numeric).norm(), 1e-3);
  }
}

TEST(StereoCalibrationFile, RoundTripsAndIsReadableByOpenCv) {
  const Rig rig = testRig();
  const std::string path = tempPath("roundtrip");
  saveStereoCalibration(path, rig);
  const Rig loaded = loadStereoCalibration(path);
  for (CameraIndex i = 0; i < 2; ++i) {
    EXPECT_TRUE(loaded.camera(i).T_world_cam.isApprox(rig.camera(i).T_world_cam, 1e-12));
    EXPECT_EQ(loaded.camera(i).model.intrinsics().K(), rig.camera(i).model.intrinsics().K());
  }
  // The cv::stereoCalibrate convention: x_cam1 = R x_cam0 + T.
  cv::FileStorage fs(path, cv::FileStorage::READ);
  cv::Mat r, t;
  fs["R"] >> r;
  fs["T"] >> t;
  const Vec3 p_cam0(0.1, 0.2, 1.0);
  const Vec3 p_cam1 = rig.relativePose(0, 1) * p_cam0;
  for (int row = 0; row < 3; ++row) {
    double value = t.at<double>(row);
    for (int col = 0; col < 3; ++col) value += r.at<double>(row, col) * p_cam0[col];
    EXPECT_NEAR(value, p_cam1[row], 1e-12);
  }
  EXPECT_EQ(static_cast<int>(fs["image_width"]), 1280);
}

// Each bad file is the good one with one line replaced; the error names the key and the rule.
struct BadCalibration {
  std::string name, pattern, replacement, key, rule_fragment;
};

class StereoCalibrationRejects : public ::testing::TestWithParam<BadCalibration> {};

TEST_P(StereoCalibrationRejects, OneLineNamingFileKeyAndRule) {
  // Per-case file names: ctest runs the cases in parallel.
  const std::string good_path = tempPath("good_" + GetParam().name);
  saveStereoCalibration(good_path, testRig());
  std::ifstream in(good_path);
  const std::string good((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const BadCalibration& bad = GetParam();
  const std::string text = std::regex_replace(good, std::regex(bad.pattern), bad.replacement,
                                              std::regex_constants::format_first_only);
  ASSERT_NE(text, good) << "pattern did not match: " << bad.pattern;
  const std::string path = tempPath("bad_" + bad.name);
  std::ofstream(path) << text;
  try {
    loadStereoCalibration(path);
    FAIL() << "accepted " << bad.name;
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_EQ(e.file(), path);
    EXPECT_EQ(e.key(), bad.key) << message;
    EXPECT_NE(message.find(bad.rule_fragment), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos);
  }
}

INSTANTIATE_TEST_SUITE_P(
    BadFiles, StereoCalibrationRejects,
    ::testing::Values(
        BadCalibration{"width", "image_width: 1280", "image_width: 0", "image_width", "[1, 16384]"},
        BadCalibration{"height_text", "image_height: 1024", "image_height: tall", "image_height",
                       "integer"},
        BadCalibration{"unknown", "image_height: 1024", "image_height: 1024\nbaseline: 3",
                       "baseline", "not a known key"},
        BadCalibration{"missing_k2", "K2:", "K9:", "K2", "required"},
        BadCalibration{"focal", "data: \\[ 1\\.108", "data: [ -1.108", "K1 (fx)", "> 0"},
        BadCalibration{"principal", "6\\.3950000000000000e\\+02", "9.395e+03", "K1 (cx)", "inside the image"},
        BadCalibration{"nan", "data: \\[ 1\\.1085000000000000e\\+03", "data: [ .Nan", "K1[0,0]", "finite"},
        BadCalibration{"distortion_size", "D1: !!opencv-matrix\n   rows: 1\n   cols: 5",
                       "D1: !!opencv-matrix\n   rows: 1\n   cols: 4", "D1", ""},
        BadCalibration{"rotation", "R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: \\[ 0\\.",
                       "R: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 0.5",
                       "R", "orthonormal"},
        BadCalibration{"baseline", "T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: \\[[^\\]]*\\]",
                       "T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n   data: [ 0., 0., 0. ]",
                       "T", "baseline"}),
    [](const auto& test_info) { return test_info.param.name; });

TEST(StereoCalibrationFile, MissingFileIsAnError) {
  EXPECT_THROW(loadStereoCalibration("/nonexistent/calibration.yaml"), InputError);
}

}  // namespace
}  // namespace fingertrack
