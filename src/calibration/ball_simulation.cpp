#include "fingertrack/calibration/ball_simulation.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <random>

#include <Eigen/Geometry>

#include "fingertrack/core/input_error.hpp"
#include "sampling_box.hpp"

namespace fingertrack::calibration {

Violations BallCaptureOptions::validate() const {
  Checks c;
  c.inRange("frames", frames, 1, 10'000'000).nonNegative("noise_px", noise_px);
  c.inRange("outlier_fraction", outlier_fraction, 0.0, 1.0).nonNegative("margin_px", margin_px);
  c.nonNegative("min_blob_separation_px", min_blob_separation_px).inRange("max_flex", max_flex, 0.0, degToRad(120.0));
  c.positive("rate_hz", rate_hz);
  checkBox(c, box_min, box_max);
  return c.take();
}

namespace {

using Draw = std::function<std::vector<Vec3>(std::mt19937_64&)>;

Mat3 randomRotation(std::mt19937_64& random) {
  std::normal_distribution<double> normal(0.0, 1.0);
  Eigen::Quaterniond q(normal(random), normal(random), normal(random), normal(random));
  return q.normalized().toRotationMatrix();
}

Vec3 inBox(const BallCaptureOptions& o, std::mt19937_64& random) { return uniformInBox(o.box_min, o.box_max, random); }

ChainPose randomChainPose(const BallCaptureOptions& o, std::mt19937_64& random) {
  std::uniform_real_distribution<double> flex(0.0, o.max_flex);
  ChainPose pose;
  pose.T_world_base.linear() = randomRotation(random);
  pose.alpha = flex(random);
  pose.beta = flex(random);
  return pose;
}

/// Projects the balls of accepted draws, keeps frames where every ball is in both images and no
/// two blobs merge, adds noise, shuffles each camera's blobs and plants outliers.
SimulatedBallCapture simulateFrames(const Rig& rig, BallLayout layout, const BallCaptureOptions& o, const Draw& draw) {
  throwIfInvalid("BallCaptureOptions", o.validate());
  if (rig.cameraCount() != 2) throw InputError("rig", "cameras", std::to_string(rig.cameraCount()), "must be 2");
  std::mt19937_64 random(o.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, o.noise_px);
  SimulatedBallCapture sim;
  sim.capture.layout = std::move(layout);
  const double period_ns = 1e9 / o.rate_hz;
  const long max_draws = 1000L * o.frames;
  for (long attempt = 0; attempt < max_draws && static_cast<int>(sim.balls_world.size()) < o.frames; ++attempt) {
    const std::vector<Vec3> balls = draw(random);
    if (balls.empty()) continue;
    BlobFrame frame;
    bool seen = true;
    for (CameraIndex c = 0; c < 2 && seen; ++c) {
      auto& blobs = frame.blobs[static_cast<size_t>(c)];
      for (const Vec3& ball : balls) {
        const auto pixel = rig.project(c, ball);
        seen = seen && pixel && rig.camera(c).model.inImage(*pixel, o.margin_px);
        if (!seen) break;
        for (const Vec2& other : blobs) seen = seen && (other - *pixel).norm() >= o.min_blob_separation_px;
        blobs.push_back(*pixel);
      }
    }
    if (!seen) continue;
    for (auto& blobs : frame.blobs) {
      for (Vec2& blob : blobs) blob += Vec2(noise(random), noise(random));
      std::shuffle(blobs.begin(), blobs.end(), random);
    }
    const bool outlier = unit(random) < o.outlier_fraction;
    if (outlier) {
      const size_t camera = unit(random) < 0.5 ? 0 : 1;
      const CameraModel& model = rig.camera(static_cast<CameraIndex>(camera)).model;
      auto& blobs = frame.blobs[camera];
      blobs[static_cast<size_t>(unit(random) * static_cast<double>(blobs.size())) % blobs.size()] =
          Vec2(unit(random) * (model.width() - 1), unit(random) * (model.height() - 1));
    }
    frame.t_ns = static_cast<TimeNs>(std::llround(static_cast<double>(sim.capture.frames.size()) * period_ns));
    sim.capture.frames.push_back(std::move(frame));
    sim.balls_world.push_back(balls);
    sim.outlier.push_back(outlier);
  }
  if (static_cast<int>(sim.balls_world.size()) < o.frames)
    throw InputError("BallCaptureOptions", "box_min", "", "the poses hardly fit the common field of view");
  return sim;
}

std::vector<Vec3> markersOf(const GloveModel& glove, const ChainPose& pose) {
  const MarkerSet markers = markerPositions(glove, pose);
  return {markers.begin(), markers.end()};
}

}  // namespace

SimulatedBallCapture simulateGloveCapture(const Rig& rig, const GloveModel& glove, const BallCaptureOptions& o) {
  throwIfInvalid("glove", glove.validate());
  return simulateFrames(rig, gloveLayout(glove), o, [&](std::mt19937_64& random) {
    ChainPose pose = randomChainPose(o, random);
    pose.T_world_base.translation() = inBox(o, random);
    return markersOf(glove, pose);
  });
}

SimulatedBallCapture simulateWandCapture(const Rig& rig, double length_m, const BallCaptureOptions& o) {
  return simulateFrames(rig, wandLayout(length_m), o, [&](std::mt19937_64& random) {
    const Vec3 centre = inBox(o, random);
    const Vec3 half = 0.5 * length_m * randomRotation(random).col(0);
    return std::vector<Vec3>{centre - half, centre + half};
  });
}

SimulatedBallCapture simulatePivotCapture(const Rig& rig, const GloveModel& glove, const Vec3& pivot_world,
                                          const BallCaptureOptions& o) {
  throwIfInvalid("glove", glove.validate());
  return simulateFrames(rig, gloveLayout(glove), o, [&](std::mt19937_64& random) {
    ChainPose pose = randomChainPose(o, random);
    pose.T_world_base.translation() += pivot_world - tipPose(glove, pose).translation();
    std::vector<Vec3> balls = markersOf(glove, pose);
    // The finger rests on the table with its tip: every ball above it.
    for (const Vec3& ball : balls)
      if (ball.z() < pivot_world.z() + glove.ball_diameter) return std::vector<Vec3>{};
    return balls;
  });
}

}  // namespace fingertrack::calibration
