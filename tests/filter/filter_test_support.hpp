#pragma once
// Measurement-level simulation for the filter tests: a converging stereo pair about 1 m from the
// finger, smooth chain-pose trajectories and noisy markers and pixels straight from the truth.
#include <cmath>
#include <random>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/filter/finger_filter.hpp"
#include "fingertrack/model/glove.hpp"

namespace fingertrack::testing {

inline Pose3 lookAt(const Vec3& eye, const Vec3& target) {
  const Vec3 z = (target - eye).normalized();
  const Vec3 x = z.cross(Vec3::UnitZ()).normalized();
  Pose3 pose = Pose3::Identity();
  pose.linear() << x, z.cross(x), z;
  pose.translation() = eye;
  return pose;
}

inline const Vec3 kWorkspaceCentre(0.0, 0.0, 0.12);

/// Two cameras 0.4 m apart, 1 m from the workspace centre, converging on it.
inline Rig stereoRig() {
  const CameraIntrinsics in;
  return Rig({RigCamera{CameraModel(in), lookAt(Vec3(-0.2, -0.85, 0.6), kWorkspaceCentre)},
              RigCamera{CameraModel(in), lookAt(Vec3(0.2, -0.85, 0.6), kWorkspaceCentre)}});
}

/// Smooth motion: sinusoidal drift of p0, a wobble of the hand orientation, flexion about a mean.
struct Trajectory {
  Vec3 centre = kWorkspaceCentre;
  Vec3 amplitude{0.03, 0.02, 0.015};      // m
  Vec3 frequency_hz{0.3, 0.4, 0.25};
  Vec3 phase{0.0, 1.0, 2.0};
  Vec3 wobble_amplitude{0.15, 0.1, 0.2};  // rad
  Vec3 wobble_frequency_hz{0.2, 0.3, 0.25};
  double alpha_mean = degToRad(30.0);
  double alpha_amplitude = degToRad(5.0);
  double alpha_frequency_hz = 0.3;
  double beta_ratio = 2.0 / 3.0;

  ChainPose at(double t) const {
    ChainPose pose;
    Vec3 position, wobble;
    for (int i = 0; i < 3; ++i) {
      position[i] = centre[i] + amplitude[i] * std::sin(2 * kPi * frequency_hz[i] * t + phase[i]);
      wobble[i] = wobble_amplitude[i] * std::sin(2 * kPi * wobble_frequency_hz[i] * t + phase[i]);
    }
    // Finger along world +x, bending down: the finger plane faces the cameras.
    Mat3 hand;
    hand << 1, 0, 0, 0, 0, 1, 0, -1, 0;
    pose.T_world_base.linear() = so3::exp(wobble) * hand;
    pose.T_world_base.translation() = position;
    pose.alpha = alpha_mean + alpha_amplitude * std::sin(2 * kPi * alpha_frequency_hz * t);
    pose.beta = beta_ratio * pose.alpha;
    return pose;
  }
};

/// Flexion cycles: α from 0 to 90° and back, each half in `half_period_s`.
inline Trajectory flexionTrajectory(double half_period_s = 0.35) {
  Trajectory trajectory;
  trajectory.alpha_mean = degToRad(45.0);
  trajectory.alpha_amplitude = degToRad(45.0);
  trajectory.alpha_frequency_hz = 0.5 / half_period_s;
  return trajectory;
}

inline TimeNs secondsToNs(double t) { return static_cast<TimeNs>(std::llround(t * 1e9)); }

class Sensor {
 public:
  Sensor(const GloveModel& glove, const Rig& rig, unsigned seed, double marker_sigma = 0.00015,
         double pixel_sigma_px = 0.3)
      : glove_(glove), rig_(rig), rng_(seed), marker_noise_(0.0, marker_sigma),
        pixel_noise_(0.0, pixel_sigma_px) {}

  MarkerSet noisyMarkers(const ChainPose& pose) {
    MarkerSet markers = markerPositions(glove_, pose);
    for (Vec3& m : markers) m += Vec3(marker_noise_(rng_), marker_noise_(rng_), marker_noise_(rng_));
    return markers;
  }

  /// All four markers triangulated.
  FrameMeasurements fullFrame(const ChainPose& pose, TimeNs t) {
    FrameMeasurements frame;
    frame.t = t;
    frame.markers = noisyMarkers(pose);
    frame.marker_found.fill(true);
    return frame;
  }

  /// hidden[camera][marker]: markers seen by both cameras are triangulated, markers seen by one
  /// become that camera's pixel observation, markers seen by none are missing.
  FrameMeasurements occludedFrame(const ChainPose& pose, TimeNs t,
                                  const std::array<std::array<bool, kMarkerCount>, 2>& hidden) {
    FrameMeasurements frame = fullFrame(pose, t);
    const MarkerSet truth = markerPositions(glove_, pose);
    for (int m = 0; m < kMarkerCount; ++m) {
      const size_t i = static_cast<size_t>(m);
      const bool seen0 = !hidden[0][i], seen1 = !hidden[1][i];
      frame.marker_found[i] = seen0 && seen1;
      if (seen0 != seen1) {
        const CameraIndex camera = seen0 ? 0 : 1;
        const Vec2 pixel = *rig_.project(camera, truth[i]) + Vec2(pixel_noise_(rng_), pixel_noise_(rng_));
        frame.addImagePoint(camera, m, pixel);
      }
    }
    return frame;
  }

  std::mt19937& rng() { return rng_; }

 private:
  GloveModel glove_;
  Rig rig_;
  std::mt19937 rng_;
  std::normal_distribution<double> marker_noise_;
  std::normal_distribution<double> pixel_noise_;
};

}  // namespace fingertrack::testing
