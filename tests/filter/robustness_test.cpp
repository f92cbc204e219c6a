// Randomised robustness of the filter on the tracking path: random motion, occlusions, outliers,
// garbage values, time gaps, frame drops and stale frames must never produce NaN or Inf, and the
// covariance must stay symmetric and positive definite. FT_FILTER_RANDOM_SEQUENCES sets the number
// of sequences (default 10000, the requirement). Also checks that the steps do not
// touch the heap.
#include <Eigen/Cholesky>
#include <atomic>
#include <cstdlib>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "filter_test_support.hpp"

#include "../support/malloc_counter.hpp"

namespace fingertrack {
namespace {

using testing::Sensor;
using testing::Trajectory;
using testing::secondsToNs;

bool finite(const Pose3& pose) { return pose.matrix().allFinite(); }

/// Every number of an output is finite; published covariances are symmetric and PSD.
::testing::AssertionResult outputIsSane(const FilterOutput& out) {
  bool ok = finite(out.tip) && finite(out.pose.T_world_base) && finite(out.predicted_tip) &&
            finite(out.predicted_pose.T_world_base) && std::isfinite(out.pose.alpha) &&
            std::isfinite(out.pose.beta) && std::isfinite(out.predicted_pose.alpha) &&
            std::isfinite(out.predicted_pose.beta) && out.velocity.allFinite() &&
            out.angular_velocity.allFinite() && std::isfinite(out.alpha_rate) &&
            std::isfinite(out.beta_rate) && out.tip_position_covariance.allFinite() &&
            out.orientation_covariance.allFinite();
  for (const Vec3& m : out.markers) ok = ok && m.allFinite();
  if (!ok) return ::testing::AssertionFailure() << "non-finite output";
  if (out.state == TrackingState::kLost) return ::testing::AssertionSuccess();
  for (const Mat3& c : {out.tip_position_covariance, out.orientation_covariance}) {
    if ((c - c.transpose()).norm() > 1e-12 * c.norm()) {
      return ::testing::AssertionFailure() << "asymmetric published covariance";
    }
    if (Eigen::LLT<Mat3>(c).info() != Eigen::Success) {
      return ::testing::AssertionFailure() << "published covariance not positive definite";
    }
  }
  return ::testing::AssertionSuccess();
}

::testing::AssertionResult covarianceIsSane(const FingerFilter& filter) {
  const StateMatrix& P = filter.covariance();
  if (!P.allFinite()) return ::testing::AssertionFailure() << "non-finite covariance";
  if (!(P - P.transpose()).isZero(0.0)) return ::testing::AssertionFailure() << "asymmetric covariance";
  if (Eigen::LLT<StateMatrix>(P).info() != Eigen::Success) {
    return ::testing::AssertionFailure() << "covariance not positive definite";
  }
  if (!filter.state().allFinite()) return ::testing::AssertionFailure() << "non-finite state";
  return ::testing::AssertionSuccess();
}

Trajectory randomTrajectory(std::mt19937& rng) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  Trajectory trajectory;
  const double speed = unit(rng) < 0.3 ? 4.0 : 1.0;  // some sequences are violent
  for (int i = 0; i < 3; ++i) {
    trajectory.amplitude[i] = 0.1 * unit(rng);
    trajectory.frequency_hz[i] = speed * 2.0 * unit(rng);
    trajectory.phase[i] = 6.0 * unit(rng);
    trajectory.wobble_amplitude[i] = 1.0 * unit(rng);
    trajectory.wobble_frequency_hz[i] = speed * 1.5 * unit(rng);
  }
  trajectory.alpha_mean = degToRad(90.0 * unit(rng));
  trajectory.alpha_amplitude = degToRad(60.0 * unit(rng));
  trajectory.alpha_frequency_hz = speed * 1.5 * unit(rng);
  trajectory.beta_ratio = 0.3 + 0.8 * unit(rng);
  return trajectory;
}

/// One random sequence; returns the number of outputs checked.
int randomSequence(unsigned seed) {
  const GloveModel glove;
  const Rig rig = testing::stereoRig();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  FilterOptions options;
  if (unit(rng) < 0.3) options.process.joint_model = JointModel::kRandomWalk;
  if (unit(rng) < 0.3) options.joint_constraint = JointConstraintUse::kAlways;
  FingerFilter filter(glove, rig, options);
  Sensor sensor(glove, rig, seed + 1u, 0.0001 + 0.0002 * unit(rng), 0.2 + 0.5 * unit(rng));
  const Trajectory trajectory = randomTrajectory(rng);

  int checked = 0;
  double t = 0.0;
  const int frames = 20 + static_cast<int>(60 * unit(rng));
  for (int k = 0; k < frames; ++k) {
    // Frame drops, time gaps, and the occasional stale frame.
    const double dice = unit(rng);
    if (dice < 0.1) t += (1 + static_cast<int>(4 * unit(rng))) / 120.0;
    else if (dice < 0.13) t += 0.05 + 0.5 * unit(rng);
    const double frame_t = dice > 0.98 ? t - 0.05 : t;
    t += 1 / 120.0;

    const ChainPose truth = trajectory.at(frame_t);
    std::array<std::array<bool, kMarkerCount>, 2> hidden{};
    const double occlusion = unit(rng) < 0.4 ? unit(rng) * 0.6 : 0.0;
    for (auto& camera : hidden) {
      for (bool& h : camera) h = unit(rng) < occlusion;
    }
    FrameMeasurements frame = sensor.occludedFrame(truth, secondsToNs(frame_t), hidden);
    // Outliers: wrong blobs, wrong identities and garbage values.
    for (size_t m = 0; m < kMarkerCount; ++m) {
      const double outlier = unit(rng);
      if (outlier < 0.03) frame.markers[m] += 0.05 * Vec3(unit(rng) - 0.5, unit(rng) - 0.5, unit(rng) - 0.5);
      else if (outlier < 0.035) frame.markers[m] = frame.markers[(m + 1) % kMarkerCount];
      else if (outlier < 0.037) frame.markers[m].x() = std::numeric_limits<double>::quiet_NaN();
      else if (outlier < 0.039) frame.markers[m].y() = 1e12;
    }
    for (int i = 0; i < frame.image_point_count; ++i) {
      ImageObservation& point = frame.image_points[static_cast<size_t>(i)];
      const double outlier = unit(rng);
      if (outlier < 0.03) point.pixel_px += Vec2(200 * unit(rng), -200 * unit(rng));
      else if (outlier < 0.035) point.marker = static_cast<int>(8 * unit(rng)) - 2;
      else if (outlier < 0.04) point.camera = static_cast<int>(5 * unit(rng)) - 1;
      else if (outlier < 0.042) point.pixel_px.x() = std::numeric_limits<double>::infinity();
    }
    if (unit(rng) < 0.02) frame.image_point_count = kMaxImageObservations + 3;  // caller bug

    const FilterOutput out = filter.step(frame);
    const auto prior = filter.predictedMarkers(secondsToNs(frame_t + 0.02));
    ::testing::AssertionResult sane = outputIsSane(out);
    if (sane && out.state != TrackingState::kLost) sane = covarianceIsSane(filter);
    if (sane && prior) {
      for (const Vec3& m : *prior) {
        if (!m.allFinite()) sane = ::testing::AssertionFailure() << "non-finite prior";
      }
    }
    EXPECT_TRUE(sane) << "seed " << seed << " frame " << k;
    if (!sane) return checked;
    ++checked;
  }
  return checked;
}

TEST(FingerFilterRobustness, RandomSequencesNeverProduceNanAndKeepTheCovariancePositiveDefinite) {
  const char* env = std::getenv("FT_FILTER_RANDOM_SEQUENCES");
  const int sequences = env ? std::atoi(env) : 10000;
  long checked = 0;
  for (int s = 0; s < sequences; ++s) {
    checked += randomSequence(5000u + static_cast<unsigned>(s));
    if (HasFailure()) break;
  }
  std::printf("%d random sequences, %ld outputs checked\n", sequences, checked);
  EXPECT_GT(checked, 20L * sequences);
}

TEST(FingerFilterRobustness, StepsDoNotAllocate) {
#if defined(FT_UNDER_ASAN)
  GTEST_SKIP() << "allocation counting replaces malloc, which AddressSanitizer owns; the release "
                  "build runs this test";
#endif
  const GloveModel glove;
  const Rig rig = testing::stereoRig();
  FingerFilter filter(glove, rig);
  Sensor sensor(glove, rig, 77);
  const Trajectory trajectory;
  std::array<std::array<bool, kMarkerCount>, 2> hidden{};
  hidden[0][1] = hidden[1][3] = true;
  std::vector<FrameMeasurements> frames;
  for (int k = 0; k < 200; ++k) {
    const double t = k / 120.0;
    frames.push_back(k % 3 ? sensor.fullFrame(trajectory.at(t), secondsToNs(t))
                           : sensor.occludedFrame(trajectory.at(t), secondsToNs(t), hidden));
  }
  frames[150].markers[2].x() += 0.03;  // an outlier takes the rejection path too
  filter.step(frames[0]);
  g_allocations = 0;
  g_counting = true;
  int tracking = 0;
  for (size_t k = 1; k < frames.size(); ++k) {
    const FilterOutput out = filter.step(frames[k]);
    tracking += out.state == TrackingState::kTracking;
    const auto prior = filter.predictedMarkers(frames[k].t + secondsToNs(1 / 120.0));
    tracking += prior ? 0 : -1000;
    filter.updateJointConstraint();
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_EQ(tracking, static_cast<int>(frames.size()) - 1);
  EXPECT_GE(filter.counters().markers_rejected, 1);
  EXPECT_GT(filter.counters().image_points_accepted, 100);
}

}  // namespace
}  // namespace fingertrack
