// The client helper against an exact rigid constant-velocity motion (extrapolation_case.txt,
// shared with pose_extrapolation_test.py).
#include "fingertrack/publish/pose_extrapolation.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

namespace fingertrack::client {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

std::map<std::string, std::vector<std::string>> readCase() {
  std::ifstream file(FT_SOURCE_DIR "/tests/publish/extrapolation_case.txt");
  EXPECT_TRUE(file.good());
  std::map<std::string, std::vector<std::string>> values;
  std::string line;
  while (std::getline(file, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::string key;
    fields >> key;
    for (std::string value; fields >> value;) values[key].push_back(value);
  }
  return values;
}

struct Motion {
  std::map<std::string, std::vector<std::string>> raw = readCase();
  std::vector<double> numbers(const std::string& key) const {
    std::vector<double> out;
    for (const std::string& v : raw.at(key)) out.push_back(std::stod(v));
    return out;
  }
  Vec3 vec(const std::string& key, size_t first = 0) const {
    const std::vector<double> n = numbers(key);
    return Vec3(n.at(first), n.at(first + 1), n.at(first + 2));
  }
  Mat3 mat(const std::string& key) const {
    const std::vector<double> n = numbers(key);
    return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(n.data());
  }
  static Mat3 exp(const Vec3& r) {
    return r.norm() == 0.0 ? Mat3::Identity()
                           : Eigen::AngleAxisd(r.norm(), r.normalized()).toRotationMatrix();
  }
  std::int64_t utime() const { return std::stoll(raw.at("utime").at(0)); }

  // The truth dt seconds after utime.
  Mat3 R_world_base(double dt) const {
    return exp(vec("angular_velocity") * dt) * exp(vec("base_rotation_vector"));
  }
  Mat3 R_world_tip(double dt) const {
    return exp(vec("angular_velocity") * dt) * exp(vec("tip_rotation_vector"));
  }
  Vec3 base(double dt) const { return vec("base_position") + vec("velocity") * dt; }
  Vec3 point(const Vec3& offset, double dt) const { return base(dt) + R_world_base(dt) * offset; }

  pose_t poseAt(double dt) const {
    pose_t p{};
    p.utime = utime() + static_cast<std::int64_t>(std::llround(dt * 1e6));
    p.tracking_state = pose_t::TRACKING;
    auto put = [](const Vec3& v, double out[3]) {
      for (int i = 0; i < 3; ++i) out[i] = v[i];
    };
    auto putQ = [](const Mat3& R, double out[4]) {
      const Eigen::Quaterniond q(R);
      out[0] = q.w(), out[1] = q.x(), out[2] = q.y(), out[3] = q.z();
    };
    put(base(dt), p.base_position);
    putQ(R_world_base(dt), p.base_orientation);
    put(point(vec("tip_offset"), dt), p.tip_position);
    putQ(R_world_tip(dt), p.tip_orientation);
    for (int m = 0; m < 4; ++m) put(point(vec("marker_offsets", 3 * static_cast<size_t>(m)), dt), p.markers[m]);
    put(vec("velocity"), p.velocity);
    put(vec("angular_velocity"), p.angular_velocity);
    const Mat3 S = mat("tip_position_covariance");
    const Mat3 O = mat("orientation_covariance");
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        p.tip_position_covariance[r][c] = S(r, c);
        p.orientation_covariance[r][c] = O(r, c);
      }
    }
    p.alpha = 0.7;
    p.beta = 0.45;
    return p;
  }
};

Vec3 vecOf(const double v[3]) { return Vec3(v[0], v[1], v[2]); }
Mat3 rotationOf(const double q[4]) {
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).toRotationMatrix();
}

TEST(PoseExtrapolation, ExactForRigidConstantVelocityMotion) {
  const Motion motion;
  const pose_t start = motion.poseAt(0.0);
  const ExtrapolationNoise noise{motion.numbers("velocity_sigma").at(0),
                                 motion.numbers("angular_velocity_sigma").at(0)};
  for (double offset_us : motion.numbers("display_offsets_us")) {
    SCOPED_TRACE(offset_us);
    const double dt = offset_us * 1e-6;
    const pose_t truth = motion.poseAt(dt);
    const pose_t p = extrapolatePose(start, start.utime + static_cast<std::int64_t>(offset_us), noise);
    EXPECT_EQ(p.utime, truth.utime);
    EXPECT_LT((vecOf(p.base_position) - vecOf(truth.base_position)).norm(), 1e-14);
    EXPECT_LT((vecOf(p.tip_position) - vecOf(truth.tip_position)).norm(), 1e-14);
    for (int m = 0; m < 4; ++m) EXPECT_LT((vecOf(p.markers[m]) - vecOf(truth.markers[m])).norm(), 1e-14);
    EXPECT_LT((rotationOf(p.base_orientation) - motion.R_world_base(dt)).norm(), 1e-14);
    EXPECT_LT((rotationOf(p.tip_orientation) - motion.R_world_tip(dt)).norm(), 1e-14);
    EXPECT_NEAR(Eigen::Vector4d(p.base_orientation).norm(), 1.0, 1e-15);
    EXPECT_EQ(p.alpha, start.alpha);
    EXPECT_EQ(vecOf(p.velocity), vecOf(start.velocity));
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        const double grow_p = r == c ? dt * dt * noise.velocity_sigma * noise.velocity_sigma : 0.0;
        const double grow_o =
            r == c ? dt * dt * noise.angular_velocity_sigma * noise.angular_velocity_sigma : 0.0;
        EXPECT_DOUBLE_EQ(p.tip_position_covariance[r][c], start.tip_position_covariance[r][c] + grow_p);
        EXPECT_DOUBLE_EQ(p.orientation_covariance[r][c], start.orientation_covariance[r][c] + grow_o);
      }
    }
  }
}

TEST(PoseExtrapolation, LostPoseOnlyGetsTheNewTime) {
  pose_t lost = Motion().poseAt(0.0);
  lost.tracking_state = pose_t::LOST;
  const pose_t p = extrapolatePose(lost, lost.utime + 30'000);
  EXPECT_EQ(p.utime, lost.utime + 30'000);
  EXPECT_EQ(vecOf(p.tip_position), vecOf(lost.tip_position));
  EXPECT_EQ(p.tip_position_covariance[0][0], lost.tip_position_covariance[0][0]);
}

}  // namespace
}  // namespace fingertrack::client
