// StepPublisher (over udpm, in a private network namespace) and CalibrationHealth.
#include "fingertrack/publish/step_publisher.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "fingertrack/core/input_error.hpp"
#include "publish_test_support.hpp"

namespace fingertrack {
namespace {

constexpr const char* kSubscriberUrl = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304";

TEST(StepPublisher, PosePredictedPoseAndGrabEventOfAStep) {
  FT_RUN_IN_PRIVATE_NETNS();
  test::RawSubscriber poses(kSubscriberUrl, kPoseChannel);
  test::RawSubscriber predicted(kSubscriberUrl, kPredictedPoseChannel);
  test::RawSubscriber grabs(kSubscriberUrl, kGrabChannel);
  ASSERT_TRUE(poses.ok() && predicted.ok() && grabs.ok());
  LcmPublisher publisher({.threaded = false});
  StepPublisher steps(publisher, test::sampleGlove());
  std::vector<std::vector<std::uint8_t>> expected_poses, expected_predicted, expected_grabs;
  for (int i = 0; i < 12; ++i) {
    const TrackStep step = test::sampleStep(i);
    const FrameMetadata frame{step.filter.t, 1'000'000, i};
    ASSERT_TRUE(steps.publish(step, frame, monotonicNowNs()));
    pose_t pose;
    toPose(step, frame, test::sampleGlove(), pose);
    expected_poses.push_back(test::encoded(pose));
    toPredictedPose(step, frame, test::sampleGlove(), pose);
    expected_predicted.push_back(test::encoded(pose));
    grab_event_t grab;
    if (toGrabEvent(step, frame, test::sampleGlove(), grab)) expected_grabs.push_back(test::encoded(grab));
  }
  ASSERT_EQ(expected_grabs.size(), 2u);  // frames 5 (grab) and 10 (release)
  EXPECT_EQ(poses.receive(12), expected_poses);
  EXPECT_EQ(predicted.receive(12), expected_predicted);
  EXPECT_EQ(grabs.receive(2), expected_grabs);
  // Latency is measured on the current pose only.
  EXPECT_EQ(publisher.stats().latency_samples, 12);
}

/// A full chain along x whose links are off the glove's by `offsets_mm`.
FrameMeasurements chain(const GloveModel& glove, const std::array<double, 3>& offsets_mm) {
  FrameMeasurements frame;
  frame.marker_found = {true, true, true, true};
  Vec3 p = Vec3(0.1, 0.2, 0.3);
  frame.markers[0] = p;
  for (size_t link = 0; link < 3; ++link) {
    p += Vec3(0.6, 0.8, 0.0) * (glove.link_lengths[link] + offsets_mm[link] / 1000.0);
    frame.markers[link + 1] = p;
  }
  return frame;
}

TEST(CalibrationHealth, RunningRmsOfLinkLengthResiduals) {
  const GloveModel glove = test::sampleGlove();
  CalibrationHealth health(glove, {.window = 4, .tolerance_mm = 1.0});
  EXPECT_TRUE(health.ok());
  EXPECT_EQ(health.residualRmsMm(), (std::array<double, 3>{0.0, 0.0, 0.0}));

  // Plain mean of squares over the first `window` chains: ±0.3 mm → RMS 0.3 mm.
  health.update(chain(glove, {0.3, -0.5, 0.0}));
  health.update(chain(glove, {-0.3, 0.5, 0.0}));
  const std::array<double, 3> rms = health.residualRmsMm();
  EXPECT_NEAR(rms[0], 0.3, 1e-9);
  EXPECT_NEAR(rms[1], 0.5, 1e-9);
  EXPECT_NEAR(rms[2], 0.0, 1e-9);
  EXPECT_TRUE(health.ok());

  // Incomplete and non-finite chains do not count.
  FrameMeasurements partial = chain(glove, {5.0, 5.0, 5.0});
  partial.marker_found[2] = false;
  health.update(partial);
  FrameMeasurements broken = chain(glove, {0.0, 0.0, 0.0});
  broken.markers[3].x() = std::numeric_limits<double>::quiet_NaN();
  health.update(broken);
  EXPECT_EQ(health.chains(), 2);

  // A glove file 2 mm off in the last link: after many chains the RMS approaches 2 mm.
  for (int i = 0; i < 100; ++i) health.update(chain(glove, {0.0, 0.0, 2.0}));
  EXPECT_NEAR(health.residualRmsMm()[2], 2.0, 1e-6);
  EXPECT_NEAR(health.residualRmsMm()[0], 0.0, 1e-6);
  EXPECT_FALSE(health.ok());

  EXPECT_THROW(CalibrationHealth(glove, {.window = 0}), InputError);
}

}  // namespace
}  // namespace fingertrack
