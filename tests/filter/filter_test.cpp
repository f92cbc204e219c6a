// Behaviour of the finger filter on measurement-level simulations (no rendering): convergence,
// accuracy against raw markers, occlusions carried by image observations, gating, lifecycle and
// covariance consistency (NEES).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "filter_test_support.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/filter/ekf_update.hpp"
#include "fingertrack/filter/finger_filter.hpp"
#include "fingertrack/filter/process_model.hpp"

namespace fingertrack {
namespace {

using testing::Sensor;
using testing::Trajectory;
using testing::secondsToNs;

constexpr double kFps = 120.0;
using Hidden = std::array<std::array<bool, kMarkerCount>, 2>;

double tipError(const GloveModel& glove, const FilterOutput& out, const ChainPose& truth) {
  return (out.tip.translation() - tipPose(glove, truth).translation()).norm();
}

struct RunStats {
  double tip_rmse = 0.0;
  double raw_tip_rmse = 0.0;
  double alpha_rmse = 0.0;
  double max_tip_error = 0.0;
  /// √(mean trace of the published tip covariance): what the filter claims the rmse is.
  double claimed_tip_rmse = 0.0;
  int frames = 0;
  int not_tracking = 0;
};

/// Runs the filter over [0, duration_s) at kFps and accumulates errors over [from_s, to_s).
RunStats run(FingerFilter& filter, Sensor& sensor, const Trajectory& trajectory, double duration_s,
             double from_s, double to_s,
             const std::function<Hidden(double)>& hidden_at = [](double) { return Hidden{}; }) {
  RunStats stats;
  const GloveModel& glove = filter.glove();
  double tip_sq = 0, raw_sq = 0, alpha_sq = 0, claimed_sq = 0;
  for (int k = 0; k < static_cast<int>(duration_s * kFps); ++k) {
    const double t = k / kFps;
    const ChainPose truth = trajectory.at(t);
    const FrameMeasurements frame = sensor.occludedFrame(truth, secondsToNs(t), hidden_at(t));
    const FilterOutput out = filter.step(frame);
    if (t < from_s || t >= to_s) continue;
    ++stats.frames;
    if (out.state != TrackingState::kTracking) ++stats.not_tracking;
    const double error = tipError(glove, out, truth);
    stats.max_tip_error = std::max(stats.max_tip_error, error);
    tip_sq += error * error;
    claimed_sq += out.tip_position_covariance.trace();
    alpha_sq += std::pow(out.pose.alpha - truth.alpha, 2);
    if (frame.fullChain()) {
      raw_sq += (tipPose(glove, chainPoseFromMarkers(frame.markers)).translation() -
                 tipPose(glove, truth).translation()).squaredNorm();
    }
  }
  stats.tip_rmse = std::sqrt(tip_sq / stats.frames);
  stats.raw_tip_rmse = std::sqrt(raw_sq / stats.frames);
  stats.alpha_rmse = std::sqrt(alpha_sq / stats.frames);
  stats.claimed_tip_rmse = std::sqrt(claimed_sq / stats.frames);
  return stats;
}

FingerFilter makeFilter(FilterOptions options = {}) {
  return FingerFilter(GloveModel{}, testing::stereoRig(), options);
}

TEST(FingerFilter, InvalidOptionsAreRejectedAtConstruction) {
  FilterOptions options;
  options.marker_sigma = -1.0;
  EXPECT_THROW(makeFilter(options), InputError);
  options = {};
  options.process.jerk_noise = 0.0;
  const Violations violations = options.validate();
  ASSERT_EQ(violations.size(), 1u);
  EXPECT_EQ(violations[0].key, "process.jerk_noise");
  EXPECT_TRUE(FilterOptions{}.validate().empty());
}

TEST(FingerFilter, StartsFromTheFirstFullChainAndConverges) {
  FingerFilter filter = makeFilter();
  Sensor sensor(filter.glove(), testing::stereoRig(), 11);
  const Trajectory trajectory;
  EXPECT_EQ(filter.trackingState(), TrackingState::kLost);
  EXPECT_FALSE(filter.predictedMarkers(0));

  // A partial chain cannot start the filter; the first full one does, in that very frame.
  FrameMeasurements partial = sensor.fullFrame(trajectory.at(0), 0);
  partial.marker_found[3] = false;
  EXPECT_EQ(filter.step(partial).state, TrackingState::kLost);
  const FilterOutput first = filter.step(sensor.fullFrame(trajectory.at(1 / kFps), secondsToNs(1 / kFps)));
  EXPECT_EQ(first.state, TrackingState::kTracking);
  EXPECT_EQ(filter.counters().starts, 1);
  EXPECT_LT(tipError(filter.glove(), first, trajectory.at(1 / kFps)), 0.002);

  const RunStats stats = run(filter, sensor, trajectory, 1.0, 0.5, 1.0);
  std::printf("converged: tip rmse %.3f mm, max %.3f mm\n", stats.tip_rmse * 1e3, stats.max_tip_error * 1e3);
  EXPECT_EQ(stats.not_tracking, 0);
  EXPECT_LT(stats.tip_rmse, 0.0004);
  EXPECT_LT(stats.max_tip_error, 0.001);
}

TEST(FingerFilter, TipIsMoreAccurateThanFromRawMarkersOnASlowTrajectory) {
  FingerFilter filter = makeFilter();
  Sensor sensor(filter.glove(), testing::stereoRig(), 12);
  const RunStats stats = run(filter, sensor, Trajectory{}, 4.0, 1.0, 4.0);
  std::printf("slow: tip rmse %.3f mm (raw %.3f mm), alpha rmse %.3f deg\n", stats.tip_rmse * 1e3,
              stats.raw_tip_rmse * 1e3, radToDeg(stats.alpha_rmse));
  EXPECT_EQ(stats.not_tracking, 0);
  EXPECT_LT(stats.tip_rmse, stats.raw_tip_rmse);
  EXPECT_LT(stats.tip_rmse, 0.0003);
  EXPECT_LT(radToDeg(stats.alpha_rmse), 0.5);
}

TEST(FingerFilter, FollowsFastFlexionCycles) {
  // α 0 → 90° in 0.35 s and back, as in a grab.
  FingerFilter filter = makeFilter();
  Sensor sensor(filter.glove(), testing::stereoRig(), 13);
  const RunStats stats = run(filter, sensor, testing::flexionTrajectory(), 4.0, 0.5, 4.0);
  std::printf("flexion: tip rmse %.3f mm (raw %.3f mm), alpha rmse %.3f deg\n", stats.tip_rmse * 1e3,
              stats.raw_tip_rmse * 1e3, radToDeg(stats.alpha_rmse));
  EXPECT_EQ(stats.not_tracking, 0);
  EXPECT_LT(stats.tip_rmse, stats.raw_tip_rmse);
  EXPECT_LT(radToDeg(stats.alpha_rmse), 0.5);
}

TEST(FingerFilter, RandomWalkJointsStillTrackFlexionButLag) {
  // The paper's time update as an option: works, at a visibly higher α error than constant rate.
  FilterOptions random_walk;
  random_walk.process.joint_model = JointModel::kRandomWalk;
  FingerFilter paper = makeFilter(random_walk);
  FingerFilter rate = makeFilter();
  Sensor sensor_a(paper.glove(), testing::stereoRig(), 14);
  Sensor sensor_b(rate.glove(), testing::stereoRig(), 14);
  const RunStats a = run(paper, sensor_a, testing::flexionTrajectory(), 3.0, 0.5, 3.0);
  const RunStats b = run(rate, sensor_b, testing::flexionTrajectory(), 3.0, 0.5, 3.0);
  std::printf("flexion alpha rmse: random walk %.3f deg, constant rate %.3f deg\n",
              radToDeg(a.alpha_rmse), radToDeg(b.alpha_rmse));
  EXPECT_EQ(a.not_tracking, 0);
  EXPECT_LT(radToDeg(a.alpha_rmse), 2.0);
  EXPECT_LT(b.alpha_rmse, a.alpha_rmse);
}

/// Tracks 1 s with all markers, then 1.5 s with the given pattern; errors over the occlusion.
/// Without image points the markers seen by one camera are dropped instead.
RunStats occlusionRun(const Hidden& pattern, unsigned seed, bool use_image_points = true) {
  // The sensor has the design noise, so the published covariance is judged under it.
  FilterOptions options;
  options.reported_marker_sigma = options.marker_sigma;
  options.reported_image_sigma_px = options.image_sigma_px;
  options.reported_process = options.process;
  FingerFilter filter = makeFilter(options);
  Sensor sensor(filter.glove(), testing::stereoRig(), seed);
  Hidden applied = pattern;
  if (!use_image_points) {
    for (size_t m = 0; m < kMarkerCount; ++m) applied[0][m] = applied[1][m] = pattern[0][m] || pattern[1][m];
  }
  return run(filter, sensor, Trajectory{}, 2.5, 1.0, 2.5,
             [&](double t) { return t >= 1.0 ? applied : Hidden{}; });
}

void expectHonestCovariance(const RunStats& stats) {
  EXPECT_GT(stats.claimed_tip_rmse, 0.7 * stats.tip_rmse);
  EXPECT_LT(stats.claimed_tip_rmse, 2.0 * stats.tip_rmse);
}

TEST(FingerFilter, OneMarkerLostInEachCameraStaysTrackedAndAccurate) {
  Hidden pattern{};
  pattern[0][1] = true;  // camera 0 loses p1, camera 1 loses p3
  pattern[1][3] = true;
  const RunStats stats = occlusionRun(pattern, 15);
  const RunStats without = occlusionRun(pattern, 15, false);
  std::printf("one lost per camera: tip rmse %.3f mm (claimed %.3f mm), max %.3f mm; "
              "without image points %.3f mm\n", stats.tip_rmse * 1e3, stats.claimed_tip_rmse * 1e3,
              stats.max_tip_error * 1e3, without.tip_rmse * 1e3);
  EXPECT_EQ(stats.not_tracking, 0);
  EXPECT_LT(stats.tip_rmse, 0.0008);
  EXPECT_LT(stats.max_tip_error, 0.002);
  EXPECT_LT(stats.tip_rmse, without.tip_rmse);
  expectHonestCovariance(stats);
}

TEST(FingerFilter, TwoMarkersLostInOneCameraStaysTrackedAndAccurate) {
  // The distal markers seen by one camera only; with the finger plane facing the cameras their
  // depth (the roll) is the weak direction, and the covariance says so.
  Hidden pattern{};
  pattern[0][2] = true;
  pattern[0][3] = true;
  const RunStats stats = occlusionRun(pattern, 16);
  const RunStats without = occlusionRun(pattern, 16, false);
  std::printf("two lost in one camera: tip rmse %.3f mm (claimed %.3f mm), max %.3f mm; "
              "without image points %.3f mm\n", stats.tip_rmse * 1e3, stats.claimed_tip_rmse * 1e3,
              stats.max_tip_error * 1e3, without.tip_rmse * 1e3);
  EXPECT_EQ(stats.not_tracking, 0);
  EXPECT_LT(stats.tip_rmse, 0.002);
  EXPECT_LT(stats.max_tip_error, 0.005);
  EXPECT_LT(stats.tip_rmse, 0.5 * without.tip_rmse);
  expectHonestCovariance(stats);
}

TEST(FingerFilter, ConstraintHoldsBetaWhenTheTipIsInvisible) {
  Hidden pattern{};
  pattern[0][3] = true;  // p3 seen by no camera: β is observable only through the constraint
  pattern[1][3] = true;
  FingerFilter with = makeFilter();
  FilterOptions no_constraint;
  no_constraint.joint_constraint = JointConstraintUse::kNever;
  FingerFilter without = makeFilter(no_constraint);
  const Trajectory trajectory;
  for (FingerFilter* filter : {&with, &without}) {
    Sensor sensor(filter->glove(), testing::stereoRig(), 17);
    double beta_sq = 0;
    int frames = 0;
    for (int k = 0; k < static_cast<int>(3.0 * kFps); ++k) {
      const double t = k / kFps;
      const ChainPose truth = trajectory.at(t);
      const FilterOutput out = filter->step(sensor.occludedFrame(truth, secondsToNs(t), t >= 1.0 ? pattern : Hidden{}));
      if (t < 1.0) continue;
      EXPECT_EQ(out.state, TrackingState::kTracking);
      EXPECT_FALSE(out.marker_visible[3]);
      beta_sq += std::pow(out.pose.beta - truth.beta, 2);
      ++frames;
    }
    const double beta_rmse_deg = radToDeg(std::sqrt(beta_sq / frames));
    std::printf("tip invisible for 2 s, %s constraint: beta rmse %.3f deg\n",
                filter == &with ? "with" : "without", beta_rmse_deg);
    if (filter == &with) {
      EXPECT_LT(beta_rmse_deg, 0.5);
      EXPECT_GT(with.counters().constraints_accepted, 2 * static_cast<int>(kFps) - 5);
    }
  }
  EXPECT_EQ(without.counters().constraints_accepted, 0);
}

TEST(FingerFilter, GatingRejectsAGrossOutlierAndCountsIt) {
  FingerFilter filter = makeFilter();
  Sensor sensor(filter.glove(), testing::stereoRig(), 18);
  const Trajectory trajectory;
  run(filter, sensor, trajectory, 1.0, 0.0, 1.0);
  const std::int64_t accepted_before = filter.counters().markers_accepted;
  ASSERT_EQ(filter.counters().markers_rejected, 0);

  const double t = 1.0;
  FrameMeasurements frame = sensor.fullFrame(trajectory.at(t), secondsToNs(t));
  frame.markers[2] += Vec3(0.0, 0.02, 0.0);  // 2 cm off: a reflection taken for p2
  const FilterOutput out = filter.step(frame);
  EXPECT_EQ(out.state, TrackingState::kTracking);
  EXPECT_EQ(filter.counters().markers_rejected, 1);
  EXPECT_EQ(filter.counters().markers_accepted, accepted_before + 3);
  EXPECT_FALSE(out.marker_visible[2]);
  EXPECT_TRUE(out.marker_visible[0] && out.marker_visible[1] && out.marker_visible[3]);
  EXPECT_LT(tipError(filter.glove(), out, trajectory.at(t)), 0.0005);

  // An image point 30 px off is rejected the same way.
  FrameMeasurements pixels;
  pixels.t = secondsToNs(t + 1 / kFps);
  const Vec2 truth_px = *testing::stereoRig().project(0, markerPositions(filter.glove(), trajectory.at(t + 1 / kFps))[3]);
  pixels.addImagePoint(0, 3, truth_px + Vec2(30.0, 0.0));
  filter.step(pixels);
  EXPECT_EQ(filter.counters().image_points_rejected, 1);
  EXPECT_EQ(filter.counters().image_points_accepted, 0);
}

TEST(FingerFilter, PredictsWithoutMeasurementsThenIsLostAfterLostAfterS) {
  FilterOptions options;
  options.lost_after_s = 0.1;
  FingerFilter filter = makeFilter(options);
  Sensor sensor(filter.glove(), testing::stereoRig(), 19);
  const Trajectory trajectory;
  run(filter, sensor, trajectory, 1.0, 0.0, 1.0);
  const double last_measurement_s = 1.0 - 1 / kFps;
  for (int k = 0; k < 30; ++k) {
    const double t = 1.0 + k / kFps;
    FrameMeasurements empty;
    empty.t = secondsToNs(t);
    const FilterOutput out = filter.step(empty);
    const bool expired = t - last_measurement_s > options.lost_after_s + 1e-9;
    EXPECT_EQ(out.state, expired ? TrackingState::kLost : TrackingState::kPredicting) << "t " << t;
    if (!expired) {
      // The prior the matcher receives follows the motion while predicting.
      const MarkerSet prior = *filter.predictedMarkers(secondsToNs(t));
      // Well inside the matcher's default 15 mm prior gate.
      EXPECT_LT((prior[3] - markerPositions(filter.glove(), trajectory.at(t))[3]).norm(), 0.0075);
    } else {
      EXPECT_FALSE(filter.predictedMarkers(secondsToNs(t)));
    }
  }
  EXPECT_EQ(filter.counters().resets_timeout, 1);
  // The next full chain restarts the filter within one frame.
  const double t = 1.3;
  const FilterOutput restarted = filter.step(sensor.fullFrame(trajectory.at(t), secondsToNs(t)));
  EXPECT_EQ(restarted.state, TrackingState::kTracking);
  EXPECT_EQ(filter.counters().starts, 2);
  EXPECT_LT(tipError(filter.glove(), restarted, trajectory.at(t)), 0.002);
}

TEST(FingerFilter, ConsecutiveRejectionsResetAndTheNextChainRestarts) {
  FilterOptions options;
  options.max_consecutive_rejected_steps = 4;
  FingerFilter filter = makeFilter(options);
  Sensor sensor(filter.glove(), testing::stereoRig(), 20);
  const Trajectory trajectory;
  run(filter, sensor, trajectory, 1.0, 0.0, 1.0);
  // The hand "jumps" 5 cm (say the matcher switched to another glove): rejected four times,
  // then the filter gives up on its state and restarts there.
  const Vec3 jump(0.05, 0.0, 0.0);
  for (int k = 0; k < 4; ++k) {
    const double t = 1.0 + k / kFps;
    ChainPose moved = trajectory.at(t);
    moved.T_world_base.translation() += jump;
    const FilterOutput out = filter.step(sensor.fullFrame(moved, secondsToNs(t)));
    if (k < 3) {
      EXPECT_EQ(out.state, TrackingState::kPredicting);
    } else {
      EXPECT_EQ(out.state, TrackingState::kTracking);
      EXPECT_LT(tipError(filter.glove(), out, moved), 0.002);
    }
  }
  EXPECT_EQ(filter.counters().resets_rejections, 1);
  EXPECT_EQ(filter.counters().starts, 2);
}

TEST(FingerFilter, RatesAndTheHorizonPredictionFollowTheMotion) {
  Trajectory brisk;  // ~0.3 m/s and ~1.5 rad/s
  brisk.amplitude = Vec3(0.1, 0.05, 0.05);
  brisk.frequency_hz = Vec3(0.5, 0.6, 0.4);
  brisk.wobble_amplitude = Vec3(0.5, 0.3, 0.4);
  brisk.wobble_frequency_hz = Vec3(0.5, 0.4, 0.6);
  FingerFilter filter = makeFilter();
  Sensor sensor(filter.glove(), testing::stereoRig(), 21);
  const double h = 1e-4;
  double predicted_sq = 0, hold_sq = 0, v_err_sq = 0, v_sq = 0, w_err_sq = 0, w_sq = 0;
  for (int k = 0; k < static_cast<int>(3.0 * kFps); ++k) {
    const double t = k / kFps;
    const FilterOutput out = filter.step(sensor.fullFrame(brisk.at(t), secondsToNs(t)));
    if (t < 1.0) continue;
    ASSERT_EQ(out.predicted_t, out.t + secondsToNs(0.05));
    const Vec3 future_tip = tipPose(filter.glove(), brisk.at(t + 0.05)).translation();
    predicted_sq += (out.predicted_tip.translation() - future_tip).squaredNorm();
    hold_sq += (out.tip.translation() - future_tip).squaredNorm();
    // Truth rates by central differences of the motion; ω in the world frame.
    const Vec3 v = (brisk.at(t + h).T_world_base.translation() - brisk.at(t - h).T_world_base.translation()) / (2 * h);
    const Mat3 delta = brisk.at(t - h).T_world_base.linear().transpose() * brisk.at(t + h).T_world_base.linear();
    const Vec3 w = brisk.at(t).T_world_base.linear() * so3::log(delta) / (2 * h);
    v_err_sq += (out.velocity - v).squaredNorm();
    v_sq += v.squaredNorm();
    w_err_sq += (out.angular_velocity - w).squaredNorm();
    w_sq += w.squaredNorm();
    for (const Mat3& c : {out.tip_position_covariance, out.orientation_covariance}) {
      ASSERT_LT((c - c.transpose()).norm(), 1e-12 * c.norm());
      ASSERT_EQ(Eigen::LLT<Mat3>(c).info(), Eigen::Success);
    }
  }
  std::printf("50 ms ahead: predicted %.3f mm rms, last pose held %.3f mm rms; velocity error "
              "%.1f %% rms, angular velocity error %.1f %% rms\n", std::sqrt(predicted_sq / 240) * 1e3,
              std::sqrt(hold_sq / 240) * 1e3, 100 * std::sqrt(v_err_sq / v_sq),
              100 * std::sqrt(w_err_sq / w_sq));
  EXPECT_LT(predicted_sq, 0.25 * 0.25 * hold_sq);
  EXPECT_LT(v_err_sq, 0.1 * 0.1 * v_sq);
  EXPECT_LT(w_err_sq, 0.3 * 0.3 * w_sq);
}

TEST(FingerFilter, OldFramesAreIgnored) {
  FingerFilter filter = makeFilter();
  Sensor sensor(filter.glove(), testing::stereoRig(), 22);
  const Trajectory trajectory;
  run(filter, sensor, trajectory, 1.0, 0.0, 1.0);
  const TimeNs now = filter.time();
  const std::int64_t starts = filter.counters().starts;
  const FilterOutput stale = filter.step(sensor.fullFrame(trajectory.at(0.5), secondsToNs(0.5)));
  EXPECT_EQ(filter.counters().frames_out_of_order, 1);
  EXPECT_EQ(stale.t, now);
  EXPECT_EQ(stale.state, TrackingState::kTracking);
  EXPECT_EQ(filter.counters().starts, starts);
}

/// NEES at the end of one run whose truth is sampled from a process model.
struct Nees {
  double position = 0.0;
  double orientation = 0.0;
};

/// Which noise the truth and the sensor follow, and which covariance is checked against them.
enum class NoiseTruth {
  /// The filter's design noise (options.process, marker_sigma, image_sigma_px); covariance().
  kDesign,
  /// The reported noise (reported_process, reported_*_sigma); reportedCovariance().
  kReported,
};

Nees neesOfOneRun(const FilterOptions& options, unsigned seed, bool with_occlusion,
                  NoiseTruth noise, NoiseTruth judged_by) {
  const GloveModel glove;
  const Rig rig = testing::stereoRig();
  FingerFilter filter(glove, rig, options);
  const bool reported = noise == NoiseTruth::kReported;
  Sensor sensor(glove, rig, seed, reported ? options.reported_marker_sigma : options.marker_sigma,
                reported ? options.reported_image_sigma_px : options.image_sigma_px);
  std::mt19937& rng = sensor.rng();
  std::normal_distribution<double> normal(0.0, 1.0);

  FilterState truth = stateAtRest(Trajectory{}.at(0.0));
  const double dt = 1.0 / kFps;
  StateMatrix Q;
  processNoise(reported ? options.reportedProcess() : options.process, dt, Q);
  const StateMatrix Q_sqrt = Q.llt().matrixL();
  Hidden pattern{};
  pattern[0][1] = true;
  pattern[1][3] = true;
  const int steps = static_cast<int>(1.0 * kFps);
  for (int k = 0; k < steps; ++k) {
    if (k > 0) {
      StateVector w;
      for (int j = 0; j < kStateDim; ++j) w(j) = normal(rng);
      truth = boxplus(propagateState(truth, dt, options.process.joint_model), Q_sqrt * w);
    }
    const bool occluded = with_occlusion && k > steps / 2;
    filter.step(sensor.occludedFrame(chainPose(truth), secondsToNs(k * dt), occluded ? pattern : Hidden{}));
  }
  EXPECT_EQ(filter.trackingState(), TrackingState::kTracking);
  const StateVector error = boxminus(truth, filter.state());
  const StateMatrix& P =
      judged_by == NoiseTruth::kReported ? filter.reportedCovariance() : filter.covariance();
  Nees nees;
  const Vec3 e_p = error.segment<3>(StateIndex::kPosition);
  const Vec3 e_r = error.segment<3>(StateIndex::kOrientation);
  nees.position = e_p.dot(P.block<3, 3>(StateIndex::kPosition, StateIndex::kPosition).ldlt().solve(e_p));
  nees.orientation = e_r.dot(P.block<3, 3>(StateIndex::kOrientation, StateIndex::kOrientation).ldlt().solve(e_r));
  return nees;
}

FilterOptions gentleMotionOptions() {
  FilterOptions options;
  // Gentle motion so that the truth stays a plausible hand over the run.
  options.process.jerk_noise = 2.0;
  options.process.angular_acceleration_noise = 4.0;
  options.process.joint_acceleration_noise = 20.0;
  options.initial_velocity_sigma = 0.05;
  options.initial_acceleration_sigma = 1.0;
  options.initial_angular_velocity_sigma = 0.5;
  options.initial_joint_rate_sigma = 0.5;
  return options;
}

constexpr int kNeesRuns = 100;

Nees meanNees(const FilterOptions& options, bool with_occlusion, NoiseTruth noise,
              NoiseTruth judged_by) {
  Nees mean;
  for (int run_index = 0; run_index < kNeesRuns; ++run_index) {
    const Nees nees =
        neesOfOneRun(options, 1000u + static_cast<unsigned>(run_index), with_occlusion, noise, judged_by);
    mean.position += nees.position / kNeesRuns;
    mean.orientation += nees.orientation / kNeesRuns;
  }
  return mean;
}

void expectInsideTheBand(const Nees& nees, const char* what) {
  // The sum of kNeesRuns NEES values of 3 dof is χ²(3 kNeesRuns) if the covariance tells the truth.
  const double lo = chiSquareQuantile(0.025, 3 * kNeesRuns) / kNeesRuns;
  const double hi = chiSquareQuantile(0.975, 3 * kNeesRuns) / kNeesRuns;
  std::printf("NEES over %d runs%s: position %.2f, orientation %.2f, band [%.2f, %.2f]\n", kNeesRuns,
              what, nees.position, nees.orientation, lo, hi);
  EXPECT_GT(nees.position, lo) << what;
  EXPECT_LT(nees.position, hi) << what;
  EXPECT_GT(nees.orientation, lo) << what;
  EXPECT_LT(nees.orientation, hi) << what;
}

TEST(FingerFilter, NeesIsInsideTheChiSquareBand) {
  expectInsideTheBand(meanNees(gentleMotionOptions(), false, NoiseTruth::kDesign, NoiseTruth::kDesign), "");
}

TEST(FingerFilter, NeesIsInsideTheChiSquareBandWithImageObservations) {
  expectInsideTheBand(meanNees(gentleMotionOptions(), true, NoiseTruth::kDesign, NoiseTruth::kDesign), " (occluded half)");
}

// The gains designed for 4× the actual marker noise and a livelier motion: the published
// (reported) covariance must match the errors under the actual noise, the design covariance not.
FilterOptions conservativeDesignOptions() {
  FilterOptions options = gentleMotionOptions();
  options.reported_process = options.process;
  options.reported_marker_sigma = 0.25 * options.marker_sigma;
  options.reported_image_sigma_px = 0.25 * options.image_sigma_px;
  options.process.jerk_noise *= 3.0;
  options.process.angular_acceleration_noise *= 3.0;
  options.process.joint_acceleration_noise *= 3.0;
  return options;
}

TEST(FingerFilter, ReportedCovarianceIsConsistentUnderTheActualNoise) {
  const FilterOptions options = conservativeDesignOptions();
  expectInsideTheBand(meanNees(options, false, NoiseTruth::kReported, NoiseTruth::kReported),
                      " (reported covariance)");
  expectInsideTheBand(meanNees(options, true, NoiseTruth::kReported, NoiseTruth::kReported),
                      " (reported covariance, occluded half)");
}

TEST(FingerFilter, DesignCovarianceOverstatesTheErrorsUnderTheActualNoise) {
  // The same runs judged by the covariance the gains use: far below the band, which is why the
  // output publishes the reported one.
  const Nees nees = meanNees(conservativeDesignOptions(), false, NoiseTruth::kReported,
                             NoiseTruth::kDesign);
  const double lo = chiSquareQuantile(0.025, 3 * kNeesRuns) / kNeesRuns;
  std::printf("NEES by the design covariance: position %.2f, orientation %.2f\n", nees.position,
              nees.orientation);
  EXPECT_LT(nees.position, 0.5 * lo);
  EXPECT_LT(nees.orientation, 0.5 * lo);
}

}  // namespace
}  // namespace fingertrack
