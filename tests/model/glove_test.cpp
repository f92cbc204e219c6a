#include "fingertrack/model/glove.hpp"

#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack {
namespace {

ChainPose randomPose(std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(-1, 1), flex(0, degToRad(90));
  ChainPose pose;
  pose.T_world_base.linear() = Quat(Eigen::Vector4d(unit(rng), unit(rng), unit(rng), unit(rng)).normalized())
                                   .toRotationMatrix();
  pose.T_world_base.translation() = Vec3(unit(rng), unit(rng), unit(rng)) * 0.3;
  pose.alpha = flex(rng);
  pose.beta = 2.0 / 3.0 * pose.alpha;
  return pose;
}

TEST(Glove, ForwardKinematicsKeepsLinkLengthsAndPlane) {
  const GloveModel glove;
  std::mt19937 rng(3);
  for (int trial = 0; trial < 100; ++trial) {
    const ChainPose pose = randomPose(rng);
    const MarkerSet p = markerPositions(glove, pose);
    for (int i = 0; i < 3; ++i) {
      EXPECT_NEAR((p[i + 1] - p[i]).norm(), glove.link_lengths[i], 1e-12);
    }
    const Vec3 normal = pose.T_world_base.linear().col(2);
    for (const Vec3& point : p) EXPECT_NEAR(normal.dot(point - p[0]), 0.0, 1e-12);
    // Flexion about +z bends the finger towards the base frame's +y.
    EXPECT_GT(pose.T_world_base.linear().col(1).dot(p[3] - p[1]), 0.0);
  }
}

TEST(Glove, MarkersToChainPoseInvertsForwardKinematics) {
  const GloveModel glove;
  std::mt19937 rng(4);
  for (int trial = 0; trial < 100; ++trial) {
    ChainPose pose = randomPose(rng);
    pose.alpha = std::max(pose.alpha, 0.05);
    const ChainPose back = chainPoseFromMarkers(markerPositions(glove, pose));
    EXPECT_NEAR(back.alpha, pose.alpha, 1e-9);
    EXPECT_NEAR(back.beta, pose.beta, 1e-9);
    EXPECT_TRUE(back.T_world_base.isApprox(pose.T_world_base, 1e-9));
  }
}

TEST(Glove, TipPoseFollowsTheDistalSegment) {
  GloveModel glove;
  ChainPose pose;
  pose.alpha = degToRad(90);
  pose.beta = 0;
  const Pose3 tip = tipPose(glove, pose);
  // With α = 90° the distal segment points along base +y; its pad offset y points along −x.
  const Vec3 p3 = markerPositions(glove, pose)[3];
  EXPECT_TRUE(tip.translation().isApprox(
      p3 + Vec3(-glove.tip_offset.y(), glove.tip_offset.x(), glove.tip_offset.z()), 1e-12));
}

TEST(Glove, ShippedConfigLoadsWithDefaults) {
  const GloveModel glove = loadGlove(FT_SOURCE_DIR "/config/glove.yaml");
  const GloveModel defaults;
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(glove.link_lengths[i], defaults.link_lengths[i]);
  EXPECT_DOUBLE_EQ(glove.ball_diameter, defaults.ball_diameter);
  EXPECT_TRUE(glove.tip_offset.isApprox(defaults.tip_offset));
}

TEST(Glove, SaveThenLoadRoundTrips) {
  GloveModel glove;
  glove.link_lengths = {0.041, 0.0275, 0.0185};
  glove.handedness = Handedness::kLeft;
  const auto path = (std::filesystem::temp_directory_path() / "ft_glove_roundtrip.yaml").string();
  saveGlove(path, glove);
  const GloveModel back = loadGlove(path);
  EXPECT_DOUBLE_EQ(back.link_lengths[1], 0.0275);
  EXPECT_EQ(back.handedness, Handedness::kLeft);
}

/// The keys of a glove file in order of appearance (comments and the YAML header skipped).
std::vector<std::string> keysOf(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> keys;
  for (std::string line; std::getline(in, line);)
    if (!line.empty() && line[0] != '#' && line[0] != '%' && line[0] != '-' && line.find(':') != std::string::npos)
      keys.push_back(line.substr(0, line.find(':')));
  return keys;
}

// A fitted glove (fingertrack-calibrate --fit-glove) has lengths like 46.99766 mm: the file must
// give back the same doubles, in config/glove.yaml's keys and plain sequences a user can edit.
TEST(Glove, SavedFittedGloveReadsBackIdenticallyWithTheShippedKeys) {
  GloveModel glove;
  glove.glove_id = 3;
  glove.handedness = Handedness::kLeft;
  glove.link_lengths = {0.046997663175847840, 0.028498906175915128, 0.021494826069880538};
  glove.ball_diameter = 0.0095;
  glove.tip_offset = Vec3(0.0049742172099834780, 0.0084753102527162500, -0.0010378896535241482);
  const auto path = (std::filesystem::temp_directory_path() / "ft_glove_fitted.yaml").string();
  saveGlove(path, glove);
  const GloveModel back = loadGlove(path);
  EXPECT_EQ(back.glove_id, 3);
  EXPECT_EQ(back.handedness, Handedness::kLeft);
  for (size_t i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(back.link_lengths[i], glove.link_lengths[i]) << i;
  EXPECT_DOUBLE_EQ(back.ball_diameter, glove.ball_diameter);
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(back.tip_offset[i], glove.tip_offset[i]) << i;
  EXPECT_EQ(keysOf(path), keysOf(std::string(FT_SOURCE_DIR) + "/config/glove.yaml"));
  std::ifstream in(path);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(text.find("opencv-matrix"), std::string::npos) << text;
  EXPECT_NE(text.find("link_lengths_mm: [46.99766317584784, "), std::string::npos) << text;
  std::filesystem::remove(path);
}

TEST(Glove, BadFilesNameKeyValueAndRule) {
  const auto path = (std::filesystem::temp_directory_path() / "ft_glove_bad.yaml").string();
  auto expectRejected = [&](const std::string& body, const std::string& key,
                            const std::string& rule_fragment) {
    std::ofstream(path) << "%YAML:1.0\n---\n" << body;
    try {
      loadGlove(path);
      ADD_FAILURE() << "accepted: " << body;
    } catch (const InputError& e) {
      EXPECT_EQ(e.key(), key) << e.what();
      EXPECT_NE(std::string(e.what()).find(rule_fragment), std::string::npos) << e.what();
    }
  };
  const std::string rest = "ball_diameter_mm: 9\ntip_offset_mm: [4, 9, 0]\n";
  expectRejected("link_lengths_mm: [44, 26, 42.5]\n" + rest, "link_lengths_mm[0,2]", "differ");
  expectRejected("link_lengths_mm: [44, 26]\n" + rest, "link_lengths_mm", "3 numbers");
  expectRejected("link_lengths_mm: [440, 26, 20]\n" + rest, "link_lengths_mm[0]", "[5, 150] mm");
  expectRejected("link_lengths_mm: [44, 26, 20]\nball_diameter_mm: 25\ntip_offset_mm: [4, 9, 0]\n",
                 "ball_diameter_mm", "shortest link");
  expectRejected("link_lengths_mm: [44, 26, 20]\n" + rest + "colour: red\n", "colour", "not a known key");
  expectRejected("handedness: both\nlink_lengths_mm: [44, 26, 20]\n" + rest, "handedness", "left or right");
}

}  // namespace
}  // namespace fingertrack
