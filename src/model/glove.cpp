#include "fingertrack/model/glove.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <system_error>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/core/yaml_file.hpp"

namespace fingertrack {
namespace {

constexpr double kMmPerM = 1000.0;

std::string mm(double metres) { return formatValue(metres * kMmPerM); }

}  // namespace

// Keys and values are reported as the glove file spells them (millimetres), so an error points at
// the line a user has to edit.
Violations GloveModel::validate() const {
  Checks checks;
  checks.atLeast("glove_id", glove_id, 0);
  for (size_t i = 0; i < link_lengths.size(); ++i) {
    const std::string key = "link_lengths_mm[" + std::to_string(i) + "]";
    checks.require(std::isfinite(link_lengths[i]) && link_lengths[i] >= 0.005 &&
                       link_lengths[i] <= 0.150,
                   key, mm(link_lengths[i]), "must be in [5, 150] mm");
  }
  for (size_t i = 0; i < link_lengths.size(); ++i) {
    for (size_t j = i + 1; j < link_lengths.size(); ++j) {
      const double difference = std::abs(link_lengths[i] - link_lengths[j]);
      checks.require(difference >= kMinLinkDifference,
                     "link_lengths_mm[" + std::to_string(i) + "," + std::to_string(j) + "]",
                     mm(link_lengths[i]) + ", " + mm(link_lengths[j]),
                     "link lengths must differ by >= 3 mm so the base and the tip cannot be swapped");
    }
  }
  const double shortest = std::min({link_lengths[0], link_lengths[1], link_lengths[2]});
  checks.require(std::isfinite(ball_diameter) && ball_diameter >= 0.002 && ball_diameter <= 0.030,
                 "ball_diameter_mm", mm(ball_diameter), "must be in [2, 30] mm");
  checks.require(!(ball_diameter >= shortest), "ball_diameter_mm", mm(ball_diameter),
                 "must be smaller than the shortest link (balls would overlap)");
  checks.require(tip_offset.allFinite() && tip_offset.norm() <= 0.050, "tip_offset_mm",
                 mm(tip_offset.x()) + ", " + mm(tip_offset.y()) + ", " + mm(tip_offset.z()),
                 "must be finite and at most 50 mm from p3");
  return checks.take();
}

Mat3 rotationZ(double angle) {
  return Eigen::AngleAxisd(angle, Vec3::UnitZ()).toRotationMatrix();
}

MarkerSet markerPositions(const GloveModel& glove, const ChainPose& pose) {
  const Mat3& r = pose.T_world_base.linear();
  const Vec3 x = Vec3::UnitX();
  MarkerSet p;
  p[0] = pose.T_world_base.translation();
  p[1] = p[0] + r * (glove.link_lengths[0] * x);
  p[2] = p[1] + r * rotationZ(pose.alpha) * (glove.link_lengths[1] * x);
  p[3] = p[2] + r * rotationZ(pose.alpha + pose.beta) * (glove.link_lengths[2] * x);
  return p;
}

Pose3 distalFrame(const GloveModel& glove, const ChainPose& pose) {
  Pose3 distal = Pose3::Identity();
  distal.linear() = pose.T_world_base.linear() * rotationZ(pose.alpha + pose.beta);
  distal.translation() = markerPositions(glove, pose)[3];
  return distal;
}

Pose3 tipPose(const GloveModel& glove, const ChainPose& pose) {
  Pose3 tip = distalFrame(glove, pose);
  tip.translation() += tip.linear() * glove.tip_offset;
  return tip;
}

Pose3 baseFrameFromMarkers(const Vec3& p0, const Vec3& p1, const Vec3& p2, const Vec3& fallback_z) {
  const Vec3 x = (p1 - p0).normalized();
  const Vec3 second = p2 - p1;
  Vec3 z = x.cross(second);
  // Below ~0.5° of flexion the plane normal is noise; roll then comes from the caller.
  if (z.norm() < 0.01 * second.norm()) {
    z = fallback_z - x * x.dot(fallback_z);
    if (z.norm() < 1e-6) z = x.unitOrthogonal();
  }
  z.normalize();
  Pose3 base = Pose3::Identity();
  base.linear().col(0) = x;
  base.linear().col(1) = z.cross(x);
  base.linear().col(2) = z;
  base.translation() = p0;
  return base;
}

ChainPose chainPoseFromMarkers(const MarkerSet& markers) {
  ChainPose pose;
  pose.T_world_base = baseFrameFromMarkers(markers[0], markers[1], markers[2]);
  const Mat3 r_base_world = pose.T_world_base.linear().transpose();
  const Vec3 middle = r_base_world * (markers[2] - markers[1]);
  const Vec3 distal = r_base_world * (markers[3] - markers[2]);
  pose.alpha = std::atan2(middle.y(), middle.x());
  pose.beta = std::atan2(distal.y(), distal.x()) - pose.alpha;
  return pose;
}

GloveModel loadGlove(const std::string& path) {
  const YamlMap file = YamlMap::openFile(path);
  GloveModel glove;
  glove.glove_id = file.integer("glove_id", glove.glove_id);
  const std::string hand = file.text("handedness", "right");
  if (hand != "left" && hand != "right") file.fail("handedness", "'" + hand + "'", "must be left or right");
  glove.handedness = hand == "left" ? Handedness::kLeft : Handedness::kRight;
  const Eigen::VectorXd links_mm = file.vector("link_lengths_mm", 3);
  for (int i = 0; i < 3; ++i) glove.link_lengths[static_cast<size_t>(i)] = links_mm(i) / kMmPerM;
  glove.ball_diameter = file.number("ball_diameter_mm") / kMmPerM;
  glove.tip_offset = file.vector("tip_offset_mm", 3) / kMmPerM;
  file.rejectUnknownKeys();
  throwIfInvalid(path, glove.validate());
  return glove;
}

// Written by hand rather than through cv::FileStorage, whose matrices (!!opencv-matrix) a user
// editing the file would not recognise: the layout and keys of config/glove.yaml, every number
// in its shortest form that reads back to the same double.
void saveGlove(const std::string& path, const GloveModel& glove) {
  throwIfInvalid(path, glove.validate());
  const auto number = [](double value) {
    std::array<char, 32> text{};
    const auto [end, error] = std::to_chars(text.data(), text.data() + text.size(), value);
    return error == std::errc{} ? std::string(text.data(), end) : formatValue(value);
  };
  // Appended piece by piece: GCC 12 at -O3 warns (-Wrestrict, a false positive) about
  // "[" + std::string temporaries.
  const auto mmTriple = [&](const auto& metres) {
    std::string text = "[";
    for (int i = 0; i < 3; ++i) {
      if (i > 0) text += ", ";
      text += number(metres[i] * kMmPerM);
    }
    return text + "]";
  };
  std::ofstream out(path);
  out << "%YAML:1.0\n---\n"
      << "# fingertrack glove model (config/glove.yaml explains every key). Lengths in millimetres.\n"
      << "glove_id: " << glove.glove_id << "\n"
      << "handedness: " << (glove.handedness == Handedness::kLeft ? "left" : "right") << "\n"
      << "# |p1 - p0|, |p2 - p1|, |p3 - p2|\n"
      << "link_lengths_mm: " << mmTriple(glove.link_lengths) << "\n"
      << "ball_diameter_mm: " << number(glove.ball_diameter * kMmPerM) << "\n"
      << "# fingertip hot spot relative to p3 in the distal frame\n"
      << "tip_offset_mm: " << mmTriple(glove.tip_offset) << "\n";
  out.close();
  if (!out) throw InputError(path, "glove", "", "could not be written");
}

}  // namespace fingertrack
