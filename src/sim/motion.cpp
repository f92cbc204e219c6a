#include "fingertrack/sim/motion.hpp"

#include <algorithm>
#include <cmath>

#include "fingertrack/core/input_error.hpp"
#include "random.hpp"

namespace fingertrack::sim {
namespace {

using detail::Random;

/// Minimum-jerk profile s(τ) for τ in [0, 1].
double minimumJerk(double tau) {
  tau = std::clamp(tau, 0.0, 1.0);
  const double t3 = tau * tau * tau;
  return t3 * (10.0 - 15.0 * tau + 6.0 * tau * tau);
}

/// Peak speed and acceleration of a minimum-jerk move of length L in time T: 1.875 L/T and
/// (10/√3) L/T².
constexpr double kMinJerkPeakSpeed = 1.875;
constexpr double kMinJerkPeakAccel = 5.773502691896258;

double minimumJerkDuration(double length, double peak_speed, double peak_accel) {
  return std::max(kMinJerkPeakSpeed * length / peak_speed,
                  std::sqrt(kMinJerkPeakAccel * length / peak_accel));
}

template <class Waves>
double sumWaves(const Waves& waves, double t) {
  double s = 0.0;
  for (const auto& w : waves) s += w.amplitude * std::sin(w.omega * t + w.phase);
  return s;
}

/// Resting finger orientation: x forward (+x world), bending side y down, plane normal z = +y.
Mat3 restingHand() {
  Mat3 R;
  R.col(0) = Vec3::UnitX();
  R.col(1) = -Vec3::UnitZ();
  R.col(2) = Vec3::UnitY();
  return R;
}

Mat3 rotationAbout(const Vec3& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

bool insideBox(const Vec3& p, const Vec3& centre, const Vec3& half) {
  const Vec3 d = (p - centre).cwiseAbs();
  return d.x() <= half.x() && d.y() <= half.y() && d.z() <= half.z();
}

}  // namespace

MotionScript::MotionScript(const ScenarioSpec& spec, const Reachable& reachable) : spec_(spec) {
  throwIfInvalid("scenario " + spec.name, spec.validate());
  buildTremor();
  switch (spec_.motion) {
    case MotionKind::kStill:
      break;
    case MotionKind::kDrift:
      buildDrift();
      break;
    case MotionKind::kSweeps:
      buildSweeps(reachable);
      break;
    case MotionKind::kFlexCycles:
      buildDrift();
      buildFlexCycles();
      break;
    case MotionKind::kChess:
      buildChess();
      break;
  }
  buildOcclusions();
}

void MotionScript::buildTremor() {
  Random rng(detail::hashKey(spec_.seed, detail::kStreamTremor));
  auto waves = [&](double rms) {
    std::vector<Wave> w(3);
    double power = 0.0;
    for (Wave& x : w) {
      x.amplitude = rng.uniform(0.5, 1.0);
      x.omega = 2.0 * kPi * rng.uniform(spec_.tremor_min_hz, spec_.tremor_max_hz);
      x.phase = rng.uniform(0.0, 2.0 * kPi);
      power += 0.5 * x.amplitude * x.amplitude;
    }
    for (Wave& x : w) x.amplitude *= rms / std::sqrt(power);
    return w;
  };
  for (auto& axis : tremor_) axis = waves(spec_.tremor_rms);
  // Joint tremor of ~0.15° RMS: the flexors shake as much as the arm.
  angle_tremor_ = waves(spec_.tremor_rms > 0.0 ? degToRad(0.15) : 0.0);

  // Slow variations of orientation and flexion share the tremor's generator but not its band.
  auto slow = [&](double amplitude) {
    std::vector<Wave> w(2);
    for (Wave& x : w) {
      x.amplitude = 0.5 * amplitude;
      x.omega = 2.0 * kPi * rng.uniform(0.05, 0.25);
      x.phase = rng.uniform(0.0, 2.0 * kPi);
    }
    return w;
  };
  for (auto& axis : orientation_waves_) axis = slow(degToRad(spec_.orientation_variation_deg));
  alpha_waves_ = slow(degToRad(spec_.alpha_variation_deg));
}

void MotionScript::buildDrift() {
  Random rng(detail::hashKey(spec_.seed, detail::kStreamMotion));
  double speed_sq = 0.0;
  for (int k = 0; k < 3; ++k) {
    auto& axis = drift_[static_cast<size_t>(k)];
    axis.resize(2);
    const double half = spec_.motion_half_extent[k];
    for (Wave& w : axis) {
      w.amplitude = 0.5 * half;
      w.omega = 2.0 * kPi * rng.uniform(0.05, 0.2);
      w.phase = rng.uniform(0.0, 2.0 * kPi);
      speed_sq += 0.5 * w.omega * w.omega * w.amplitude * w.amplitude;
    }
  }
  // The amplitudes keep the hand in its box; the frequencies set the speed.
  if (speed_sq > 0.0) {
    const double scale = spec_.drift_speed / std::sqrt(speed_sq);
    for (auto& axis : drift_)
      for (Wave& w : axis) w.omega *= scale;
  }
}

void MotionScript::buildSweeps(const Reachable& reachable) {
  Random rng(detail::hashKey(spec_.seed, detail::kStreamMotion));
  const double duration = spec_.durationSeconds() + 1.0;
  const Vec3& centre = spec_.hand_centre;
  const Vec3& half = spec_.motion_half_extent;
  Vec3 current = centre;
  double t = 0.3;
  bool full_speed = true;
  while (t < duration) {
    Vec3 target = current;
    for (int attempt = 0; attempt < 32; ++attempt) {
      Vec3 dir(rng.normal(), rng.normal(), spec_.sweep_vertical_weight * rng.normal());
      if (dir.norm() < 1e-6) continue;
      Vec3 candidate = current + spec_.sweep_length * dir.normalized();
      if (spec_.sweep_anywhere)
        for (int k = 0; k < 3; ++k) candidate[k] = centre[k] + half[k] * rng.uniform(-1.0, 1.0);
      if (insideBox(candidate, centre, half) && (!reachable || reachable(candidate))) {
        target = candidate;
        break;
      }
    }
    if (target == current) {
      // Boxed in a corner: head back towards the centre.
      const Vec3 back = centre - current;
      target = current + std::min(spec_.sweep_length, back.norm()) * back.normalized();
    }
    const double speed = full_speed ? spec_.sweep_peak_speed
                                    : spec_.sweep_peak_speed * rng.uniform(0.4, 0.9);
    full_speed = !full_speed;
    const double T = minimumJerkDuration((target - current).norm(), speed, spec_.sweep_peak_accel);
    segments_.push_back({t, t + T, current, target});
    current = target;
    t += T + rng.uniform(0.05, 0.25);
  }
}

void MotionScript::buildFlexCycles() {
  Random rng(detail::hashKey(spec_.seed, detail::kStreamMotion, 2));
  const double duration = spec_.durationSeconds() + 1.0;
  double t = spec_.rest_duration_s * rng.uniform(0.7, 1.3);
  while (t < duration) {
    FlexPhase f;
    f.bend_start_s = t;
    f.bend_end_s = t + spec_.bend_duration_s;
    f.stretch_start_s = f.bend_end_s + spec_.hold_duration_s * rng.uniform(0.7, 1.3);
    f.stretch_end_s = f.stretch_start_s + spec_.bend_duration_s;
    flex_.push_back(f);
    if (spec_.flex_grabs) grabs_.push_back({f.bend_start_s, f.stretch_end_s, f.bend_end_s, f.stretch_start_s});
    t = f.stretch_end_s + spec_.rest_duration_s * rng.uniform(0.7, 1.3);
  }
}

void MotionScript::buildChess() {
  const std::vector<ChessMove> moves = chessMoves(spec_);
  const GloveModel glove;  // the script aims the default glove's fingertip at the squares
  const Mat3 R = handOrientation(0.0);
  auto baseFor = [&](const ChessSquare& square, double tip_height, double alpha_deg) {
    ChainPose pose;
    pose.T_world_base.linear() = R;
    pose.alpha = degToRad(alpha_deg);
    pose.beta = spec_.beta_ratio * pose.alpha;
    const Vec3 tip_from_base = tipPose(glove, pose).translation();
    return Vec3(chessSquareCentre(square) + Vec3(0, 0, tip_height) - tip_from_base);
  };
  constexpr double kHoverHeight = 0.10;
  constexpr double kGraspHeight = 0.045;
  constexpr double kReachSpeed = 0.5;
  constexpr double kReachAccel = 4.0;
  constexpr double kVerticalMove_s = 0.4;
  const double rest = spec_.alpha_rest_deg;
  const double bent = spec_.alpha_bent_deg;

  const double duration = spec_.durationSeconds() + 1.0;
  Vec3 current = spec_.hand_centre;
  double t = 0.5;
  auto moveTo = [&](const Vec3& target, double min_duration) {
    const double T = std::max(
        min_duration,
        minimumJerkDuration((target - current).norm(), kReachSpeed, kReachAccel));
    segments_.push_back({t, t + T, current, target});
    current = target;
    t += T;
  };
  for (size_t i = 0; t < duration; ++i) {
    const ChessMove& m = moves[i % moves.size()];
    moveTo(baseFor(m.from, kHoverHeight, rest), 0.6);
    moveTo(baseFor(m.from, kGraspHeight, bent), kVerticalMove_s);
    FlexPhase f;
    f.bend_start_s = t;
    f.bend_end_s = t + spec_.bend_duration_s;
    t = f.bend_end_s + 0.15;
    moveTo(baseFor(m.from, kHoverHeight, bent), kVerticalMove_s);
    moveTo(baseFor(m.to, kHoverHeight, bent), 0.5);
    moveTo(baseFor(m.to, kGraspHeight, bent), kVerticalMove_s);
    f.stretch_start_s = t;
    f.stretch_end_s = t + spec_.bend_duration_s;
    t = f.stretch_end_s;
    flex_.push_back(f);
    grabs_.push_back({f.bend_start_s, f.stretch_end_s, f.bend_end_s, f.stretch_start_s});
    moveTo(baseFor(m.to, kHoverHeight, rest), kVerticalMove_s);
    t += 0.3;
  }
}

void MotionScript::buildOcclusions() {
  if (!spec_.occlusion.enabled) return;
  const OcclusionSettings& o = spec_.occlusion;
  Random rng(detail::hashKey(spec_.seed, detail::kStreamOcclusion));
  const double duration = spec_.durationSeconds() + 1.0;
  double t = rng.uniform(o.visible_min_s, o.visible_max_s);
  bool one_per_camera = true;
  while (t < duration) {
    OcclusionInterval iv;
    iv.start_s = t;
    iv.end_s = t + rng.uniform(o.occluded_min_s, o.occluded_max_s);
    if (one_per_camera) {
      iv.pattern = OcclusionPattern::kOnePerCamera;
      const auto a = rng.below(kMarkerCount);
      const auto b = (a + 1 + rng.below(kMarkerCount - 1)) % kMarkerCount;
      iv.hidden[0][a] = true;
      iv.hidden[1][b] = true;
    } else {
      iv.pattern = OcclusionPattern::kTwoInOneCamera;
      const auto camera = rng.below(2);
      const auto a = rng.below(kMarkerCount);
      const auto b = (a + 1 + rng.below(kMarkerCount - 1)) % kMarkerCount;
      iv.hidden[camera][a] = true;
      iv.hidden[camera][b] = true;
    }
    one_per_camera = !one_per_camera;
    occlusions_.push_back(iv);
    t = iv.end_s + rng.uniform(o.visible_min_s, o.visible_max_s);
  }
}

Vec3 MotionScript::basePosition(double t) const {
  Vec3 p = spec_.hand_centre;
  if (!segments_.empty()) {
    auto it = std::upper_bound(segments_.begin(), segments_.end(), t,
                               [](double x, const Segment& s) { return x < s.start_s; });
    if (it == segments_.begin()) {
      p = segments_.front().from;
    } else {
      const Segment& s = *std::prev(it);
      const double tau = (t - s.start_s) / (s.end_s - s.start_s);
      p = s.from + minimumJerk(tau) * (s.to - s.from);
    }
  }
  for (int k = 0; k < 3; ++k) {
    p[k] += sumWaves(drift_[static_cast<size_t>(k)], t) + sumWaves(tremor_[static_cast<size_t>(k)], t);
  }
  return p;
}

double MotionScript::alphaAt(double t) const {
  double alpha = spec_.alpha_rest_deg;
  auto it = std::upper_bound(flex_.begin(), flex_.end(), t,
                             [](double x, const FlexPhase& f) { return x < f.bend_start_s; });
  if (it != flex_.begin()) {
    const FlexPhase& f = *std::prev(it);
    const double range = spec_.alpha_bent_deg - spec_.alpha_rest_deg;
    if (t < f.bend_end_s) {
      alpha += range * minimumJerk((t - f.bend_start_s) / (f.bend_end_s - f.bend_start_s));
    } else if (t < f.stretch_start_s) {
      alpha += range;
    } else if (t < f.stretch_end_s) {
      alpha += range * (1.0 - minimumJerk((t - f.stretch_start_s) /
                                          (f.stretch_end_s - f.stretch_start_s)));
    }
  }
  return degToRad(alpha) + sumWaves(alpha_waves_, t) + sumWaves(angle_tremor_, t);
}

Mat3 MotionScript::handOrientation(double t) const {
  const double yaw = degToRad(spec_.yaw_deg) + sumWaves(orientation_waves_[0], t);
  const double pitch = degToRad(spec_.pitch_deg) + sumWaves(orientation_waves_[1], t);
  const double roll = degToRad(spec_.roll_deg) + sumWaves(orientation_waves_[2], t);
  return rotationAbout(Vec3::UnitZ(), yaw) * rotationAbout(Vec3::UnitY(), pitch) *
         restingHand() * rotationAbout(Vec3::UnitX(), roll);
}

MotionSample MotionScript::sample(double t) const {
  MotionSample s;
  s.pose.T_world_base = Pose3::Identity();
  s.pose.T_world_base.linear() = handOrientation(t);
  s.pose.T_world_base.translation() = basePosition(t);
  s.pose.alpha = alphaAt(t);
  s.pose.beta = spec_.beta_ratio * s.pose.alpha;
  auto it = std::upper_bound(grabs_.begin(), grabs_.end(), t,
                             [](double x, const GrabInterval& g) { return x < g.start_s; });
  s.grab = it != grabs_.begin() && t < std::prev(it)->end_s;
  return s;
}

std::array<bool, kMarkerCount> MotionScript::hidden(int camera, double t) const {
  if (spec_.single_marker) {
    std::array<bool, kMarkerCount> all_but_p0{};
    all_but_p0.fill(true);
    all_but_p0[0] = false;
    return all_but_p0;
  }
  if (camera < 0 || camera > 1) return {};
  auto it = std::upper_bound(occlusions_.begin(), occlusions_.end(), t,
                             [](double x, const OcclusionInterval& o) { return x < o.start_s; });
  if (it == occlusions_.begin() || t >= std::prev(it)->end_s) return {};
  return std::prev(it)->hidden[static_cast<size_t>(camera)];
}

MotionSample sampleMotion(const ScenarioSpec& spec, double t_s) {
  return MotionScript(spec).sample(t_s);
}

}  // namespace fingertrack::sim
