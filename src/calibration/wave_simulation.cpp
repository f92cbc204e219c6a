#include "fingertrack/calibration/wave_simulation.hpp"

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "fingertrack/core/input_error.hpp"
#include "sampling_box.hpp"

namespace fingertrack::calibration {

Violations WaveOptions::validate() const {
  Checks c;
  c.inRange("samples", samples, 1, 10'000'000).nonNegative("noise_px", noise_px);
  c.inRange("outlier_fraction", outlier_fraction, 0.0, 1.0).nonNegative("margin_px", margin_px);
  c.positive("rate_hz", rate_hz);
  checkBox(c, box_min, box_max);
  return c.take();
}

SimulatedWave simulateWave(const Rig& rig, const WaveOptions& options) {
  throwIfInvalid("WaveOptions", options.validate());
  if (rig.cameraCount() != 2) throw InputError("rig", "cameras", std::to_string(rig.cameraCount()), "must be 2");
  std::mt19937_64 random(options.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> noise(0.0, options.noise_px);
  SimulatedWave wave;
  const double period_ns = 1e9 / options.rate_hz;
  // Bounded so that a box outside the common view ends with a message instead of looping.
  const long max_draws = 1000L * options.samples;
  for (long draw = 0; draw < max_draws && static_cast<int>(wave.samples.size()) < options.samples; ++draw) {
    const Vec3 p = uniformInBox(options.box_min, options.box_max, random);
    PointSample sample;
    bool seen = true;
    for (CameraIndex camera = 0; camera < 2 && seen; ++camera) {
      const auto pixel = rig.project(camera, p);
      seen = pixel && rig.camera(camera).model.inImage(*pixel, options.margin_px);
      if (seen) sample.pixel[static_cast<size_t>(camera)] = *pixel + Vec2(noise(random), noise(random));
    }
    if (!seen) continue;
    const bool outlier = unit(random) < options.outlier_fraction;
    if (outlier) {
      const CameraModel& model = rig.camera(1).model;
      sample.pixel[1] = Vec2(unit(random) * (model.width() - 1), unit(random) * (model.height() - 1));
    }
    sample.t_ns = static_cast<TimeNs>(std::llround(static_cast<double>(wave.samples.size()) * period_ns));
    wave.samples.push_back(sample);
    wave.p_world.push_back(p);
    wave.outlier.push_back(outlier);
  }
  if (static_cast<int>(wave.samples.size()) < options.samples)
    throw InputError("WaveOptions", "box_min", "", "the box hardly meets the common field of view");
  return wave;
}

Rig tiltedCameraRig(const Rig& rig, CameraIndex camera, double tilt_deg) {
  Rig tilted = rig;
  Pose3& T_world_cam = tilted.camera(camera).T_world_cam;
  T_world_cam.linear() = T_world_cam.linear() * Eigen::AngleAxisd(degToRad(tilt_deg), Vec3::UnitX()).toRotationMatrix();
  return tilted;
}

}  // namespace fingertrack::calibration
