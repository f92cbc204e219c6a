// Tracker output → LCM messages, and every type through the generated C++ encode/decode.
#include "fingertrack/publish/messages.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>

#include "fingertrack/publish/pose_extrapolation.hpp"
#include "publish_test_support.hpp"

namespace fingertrack {
namespace {

using test::encoded;
using test::sampleGlove;
using test::sampleStep;

/// Decodes what `message` encodes to and checks the decoded copy encodes to the same bytes.
template <class Message>
Message roundTrip(const Message& message) {
  const std::vector<std::uint8_t> bytes = encoded(message);
  Message decoded;
  EXPECT_EQ(decoded.decode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  EXPECT_EQ(encoded(decoded), bytes);
  return decoded;
}

constexpr FrameMetadata kFrame{.t_ns = 0, .wall_offset_ns = 1'700'000'000'123'456'789, .sequence = 42};

FrameMetadata frameOf(const TrackStep& step) {
  FrameMetadata frame = kFrame;
  frame.t_ns = step.filter.t;
  return frame;
}

void expectVec(const double actual[3], const Vec3& expected) {
  for (int i = 0; i < 3; ++i) EXPECT_EQ(actual[i], expected[i]) << "component " << i;
}

void expectRotation(const double q[4], const Pose3& expected) {
  const Quat actual(q[0], q[1], q[2], q[3]);
  EXPECT_NEAR(actual.norm(), 1.0, 1e-14);
  EXPECT_LT((actual.toRotationMatrix() - expected.rotation()).norm(), 1e-14);
}

void expectMat(const double actual[3][3], const Mat3& expected) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) EXPECT_EQ(actual[r][c], expected(r, c)) << r << "," << c;
  }
}

bool allFinite(const pose_t& p) {
  bool finite = std::isfinite(p.alpha) && std::isfinite(p.beta) && std::isfinite(p.grab_strength);
  auto check = [&](const auto& array) {
    for (double v : array) finite = finite && std::isfinite(v);
  };
  for (const auto* a : {&p.tip_position, &p.base_position, &p.velocity, &p.angular_velocity}) check(*a);
  check(p.tip_orientation);
  check(p.base_orientation);
  for (const auto& row : p.markers) check(row);
  for (const auto& row : p.tip_position_covariance) check(row);
  for (const auto& row : p.orientation_covariance) check(row);
  return finite;
}

void expectClearedPose(const pose_t& p) {
  EXPECT_EQ(p.tracking_state, pose_t::LOST);
  const double identity[4] = {1, 0, 0, 0};
  EXPECT_EQ(std::memcmp(p.tip_orientation, identity, sizeof identity), 0);
  EXPECT_EQ(std::memcmp(p.base_orientation, identity, sizeof identity), 0);
  for (double v : p.tip_position) EXPECT_EQ(v, 0.0);
  for (double v : p.velocity) EXPECT_EQ(v, 0.0);
  for (const auto& row : p.tip_position_covariance) {
    for (double v : row) EXPECT_EQ(v, 0.0);
  }
  EXPECT_EQ(p.alpha, 0.0);
  for (bool v : p.marker_visible) EXPECT_FALSE(v);
}

TEST(Utime, FloorOfWallMicroseconds) {
  EXPECT_EQ(toUtime(1'999, 0), 1);
  EXPECT_EQ(toUtime(2'000, 0), 2);
  EXPECT_EQ(toUtime(0, 0), 0);
  EXPECT_EQ(toUtime(-1, 0), -1);
  EXPECT_EQ(toUtime(-1'000, 0), -1);
  EXPECT_EQ(toUtime(-1'001, 0), -2);
  EXPECT_EQ(toUtime(5'000'000'999, 1'700'000'000'000'000'000), 1'700'000'005'000'000);
}

TEST(PoseMessage, CarriesTheFilterOutputExactly) {
  const GloveModel glove = sampleGlove();
  const TrackStep step = sampleStep(4);
  pose_t built;
  toPose(step, frameOf(step), glove, built);
  const pose_t p = roundTrip(built);

  EXPECT_EQ(p.utime, (step.filter.t + kFrame.wall_offset_ns) / 1000);
  EXPECT_EQ(p.sequence, 42);
  EXPECT_EQ(p.glove_id, 3);
  EXPECT_EQ(p.handedness, pose_t::LEFT);
  EXPECT_EQ(p.tracking_state, pose_t::TRACKING);
  expectVec(p.tip_position, step.filter.tip.translation());
  expectRotation(p.tip_orientation, step.filter.tip);
  expectVec(p.base_position, step.filter.pose.T_world_base.translation());
  expectRotation(p.base_orientation, step.filter.pose.T_world_base);
  expectVec(p.velocity, step.filter.velocity);
  expectVec(p.angular_velocity, step.filter.angular_velocity);
  EXPECT_EQ(p.alpha, step.filter.pose.alpha);
  EXPECT_EQ(p.beta, step.filter.pose.beta);
  for (int m = 0; m < kMarkerCount; ++m) {
    expectVec(p.markers[m], step.filter.markers[static_cast<size_t>(m)]);
    EXPECT_EQ(p.marker_visible[m], step.filter.marker_visible[static_cast<size_t>(m)]);
  }
  expectMat(p.tip_position_covariance, step.filter.tip_position_covariance);
  expectMat(p.orientation_covariance, step.filter.orientation_covariance);
  EXPECT_EQ(p.grabbing, step.grab.grabbing);
  EXPECT_EQ(p.grab_strength, step.grab.strength);

  pose_t predicting;
  toPose(sampleStep(6), frameOf(sampleStep(6)), glove, predicting);
  EXPECT_EQ(roundTrip(predicting).tracking_state, pose_t::PREDICTING);
}

TEST(PoseMessage, PredictedPoseIsStampedWithItsTargetTime) {
  const GloveModel glove = sampleGlove();
  const TrackStep step = sampleStep(9);
  pose_t current;
  pose_t built;
  toPose(step, frameOf(step), glove, current);
  toPredictedPose(step, frameOf(step), glove, built);
  const pose_t p = roundTrip(built);

  EXPECT_EQ(p.utime, (step.filter.predicted_t + kFrame.wall_offset_ns) / 1000);
  EXPECT_EQ(p.utime - current.utime, 50'000);
  expectVec(p.tip_position, step.filter.predicted_tip.translation());
  expectVec(p.base_position, step.filter.predicted_pose.T_world_base.translation());
  EXPECT_EQ(p.alpha, step.filter.predicted_pose.alpha);
  const MarkerSet markers = markerPositions(glove, step.filter.predicted_pose);
  for (int m = 0; m < kMarkerCount; ++m) expectVec(p.markers[m], markers[static_cast<size_t>(m)]);
  // Grown over the 50 ms horizon by the client helper's model.
  const client::ExtrapolationNoise noise;
  const double dt = 0.05;
  EXPECT_DOUBLE_EQ(p.tip_position_covariance[1][1],
                   step.filter.tip_position_covariance(1, 1) +
                       dt * dt * noise.velocity_sigma * noise.velocity_sigma);
  EXPECT_EQ(p.tip_position_covariance[0][1], step.filter.tip_position_covariance(0, 1));
  EXPECT_DOUBLE_EQ(p.orientation_covariance[2][2],
                   step.filter.orientation_covariance(2, 2) +
                       dt * dt * noise.angular_velocity_sigma * noise.angular_velocity_sigma);
}

TEST(PoseMessage, LostPublishesZerosAtTheFrameTime) {
  TrackStep step = sampleStep(2);
  step.filter.state = TrackingState::kLost;
  FrameMetadata frame = frameOf(step);
  frame.t_ns += 1'000'000;  // the filter's own time does not count when lost
  pose_t current;
  pose_t predicted;
  toPose(step, frame, sampleGlove(), current);
  toPredictedPose(step, frame, sampleGlove(), predicted);
  expectClearedPose(roundTrip(current));
  expectClearedPose(roundTrip(predicted));
  EXPECT_EQ(current.utime, toUtime(frame.t_ns, frame.wall_offset_ns));
  EXPECT_EQ(current.grabbing, step.grab.grabbing);
}

TEST(PoseMessage, NonFiniteValuesNeverReachTheMessage) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  using Corrupt = void (*)(TrackStep&, double);
  const Corrupt corruptions[] = {
      [](TrackStep& s, double v) { s.filter.velocity.y() = v; },
      [](TrackStep& s, double v) { s.filter.angular_velocity.z() = v; },
      [](TrackStep& s, double v) { s.filter.tip.translation().x() = v; },
      [](TrackStep& s, double v) { s.filter.pose.T_world_base.linear()(1, 1) = v; },
      [](TrackStep& s, double v) { s.filter.pose.beta = v; },
      [](TrackStep& s, double v) { s.filter.markers[2].z() = v; },
      [](TrackStep& s, double v) { s.filter.tip_position_covariance(2, 0) = v; },
      [](TrackStep& s, double v) { s.filter.orientation_covariance(0, 0) = v; },
  };
  for (double bad : {nan, inf, -inf}) {
    for (const Corrupt corrupt : corruptions) {
      TrackStep step = sampleStep(1);
      corrupt(step, bad);
      step.grab.strength = bad;
      pose_t p;
      toPose(step, frameOf(step), sampleGlove(), p);
      EXPECT_TRUE(allFinite(p));
      expectClearedPose(p);
      EXPECT_EQ(p.grab_strength, 0.0);
    }
  }
  // Only the prediction broken: the current pose stays, the predicted one is LOST.
  TrackStep step = sampleStep(1);
  step.filter.predicted_pose.alpha = nan;
  pose_t current;
  pose_t predicted;
  toPose(step, frameOf(step), sampleGlove(), current);
  toPredictedPose(step, frameOf(step), sampleGlove(), predicted);
  EXPECT_EQ(current.tracking_state, pose_t::TRACKING);
  EXPECT_TRUE(allFinite(predicted));
  expectClearedPose(predicted);

  step.grab.event = {GrabEventType::kGrab, step.filter.t, Vec3(nan, 0.1, 0.2)};
  grab_event_t event;
  ASSERT_TRUE(toGrabEvent(step, frameOf(step), sampleGlove(), event));
  for (double v : event.tip_position) EXPECT_EQ(v, 0.0);
}

TEST(GrabEventMessage, OnlyWhenTheStepFiredOne) {
  const GloveModel glove = sampleGlove();
  grab_event_t event;
  event.type = 99;
  EXPECT_FALSE(toGrabEvent(sampleStep(4), frameOf(sampleStep(4)), glove, event));
  EXPECT_EQ(event.type, 99);

  for (int i : {5, 10}) {
    const TrackStep step = sampleStep(i);
    ASSERT_TRUE(toGrabEvent(step, frameOf(step), glove, event));
    const grab_event_t e = roundTrip(event);
    EXPECT_EQ(e.type, i == 5 ? grab_event_t::GRAB : grab_event_t::RELEASE);
    EXPECT_EQ(e.utime, toUtime(step.grab.event.t_ns, kFrame.wall_offset_ns));
    EXPECT_EQ(e.sequence, 42);
    EXPECT_EQ(e.glove_id, 3);
    expectVec(e.tip_position, step.grab.event.tip_position);
  }
}

TEST(StatusMessage, EveryCounterPerCamera) {
  TrackerStatus status;
  status.t_ns = 2'000'000'500;
  status.wall_offset_ns = 1'000;
  status.source = "sim:0,sim:1";
  status.uptime_s = 12.5;
  status.cameras = {{100, 1, 2, 3, 4}, {99, 5, 6, 7, 8}};
  status.pairs_made = 98;
  status.pairs_unpaired = 3;
  status.desync = true;
  status.skew_ns = 1'234'567;
  status.tracking_state = TrackingState::kPredicting;
  status.processing_p50_us = 310.5;
  status.processing_p99_us = 720.25;
  status.latency_p50_us = 400.0;
  status.latency_p99_us = std::numeric_limits<double>::quiet_NaN();
  status.messages_dropped = 7;
  status.link_length_residual_mm = {0.1, -0.2, 0.3};
  status.calibration_ok = false;
  status_t built;
  toStatus(status, built);
  const status_t s = roundTrip(built);
  EXPECT_EQ(s.utime, 2'000'001);
  EXPECT_EQ(s.source, "sim:0,sim:1");
  EXPECT_EQ(s.uptime_s, 12.5);
  ASSERT_EQ(s.camera_count, 2);
  EXPECT_EQ(s.frames_received, (std::vector<std::int64_t>{100, 99}));
  EXPECT_EQ(s.frames_dropped, (std::vector<std::int64_t>{1, 5}));
  EXPECT_EQ(s.incomplete, (std::vector<std::int64_t>{2, 6}));
  EXPECT_EQ(s.missing_packets, (std::vector<std::int64_t>{3, 7}));
  EXPECT_EQ(s.pairs_made, 98);
  EXPECT_EQ(s.pairs_unpaired, 3);
  EXPECT_TRUE(s.desync);
  EXPECT_EQ(s.skew_us, 1'234);
  EXPECT_EQ(s.tracking_state, pose_t::PREDICTING);
  EXPECT_EQ(s.processing_p50_us, 310.5);
  EXPECT_EQ(s.processing_p99_us, 720.25);
  EXPECT_EQ(s.latency_p50_us, 400.0);
  EXPECT_EQ(s.latency_p99_us, 0.0);
  EXPECT_EQ(s.messages_dropped, 7);
  EXPECT_EQ(s.link_length_residual_mm[1], -0.2);
  EXPECT_FALSE(s.calibration_ok);
}

TEST(BlobsMessage, ReplayGetsTheSameBlobsBitForBit) {
  std::vector<std::vector<Blob>> blobs(3);
  for (size_t c = 0; c < blobs.size(); ++c) {
    for (int b = 0; b < static_cast<int>(c) + 1; ++b) {
      Blob blob;
      // Values that a decimal text format would not keep exactly.
      blob.centroid_px = Vec2(100.0 / 3.0 + b, std::nextafter(200.1, 300.0) + static_cast<double>(c));
      blob.weight = 1234.5678901234567 * (b + 1);
      blob.area_px = 20 + b;
      blob.peak = 255 - b;
      blob.saturated_px = b;
      blob.min_x = 10 * b;
      blob.min_y = 11 * b;
      blob.max_x = 10 * b + 5;
      blob.max_y = 11 * b + 6;
      blob.major_axis_px = std::sqrt(2.0) * (b + 1);
      blob.minor_axis_px = 2.0 / std::sqrt(3.0);
      blobs[c].push_back(blob);
    }
  }
  blobs[1].clear();  // a camera that saw nothing
  const std::vector<std::int64_t> sequences{7, 8, 9};
  blobs_t built;
  toBlobs(kFrame, blobs, sequences, built);
  const blobs_t m = roundTrip(built);
  EXPECT_EQ(m.t_ns, kFrame.t_ns);
  EXPECT_EQ(m.utime, toUtime(kFrame.t_ns, kFrame.wall_offset_ns));
  EXPECT_EQ(m.sequence, 42);
  ASSERT_EQ(m.camera_count, 3);
  EXPECT_EQ(m.cameras[2].sequence, 9);

  std::vector<std::vector<Blob>> replayed;
  fromBlobs(m, replayed);
  ASSERT_EQ(replayed.size(), blobs.size());
  for (size_t c = 0; c < blobs.size(); ++c) {
    ASSERT_EQ(replayed[c].size(), blobs[c].size());
    for (size_t b = 0; b < blobs[c].size(); ++b) {
      const Blob& x = blobs[c][b];
      const Blob& y = replayed[c][b];
      EXPECT_EQ(std::memcmp(x.centroid_px.data(), y.centroid_px.data(), 2 * sizeof(double)), 0);
      EXPECT_EQ(std::memcmp(&x.weight, &y.weight, sizeof(double)), 0);
      EXPECT_EQ(std::memcmp(&x.major_axis_px, &y.major_axis_px, sizeof(double)), 0);
      EXPECT_EQ(std::memcmp(&x.minor_axis_px, &y.minor_axis_px, sizeof(double)), 0);
      EXPECT_EQ(std::tie(x.area_px, x.peak, x.saturated_px, x.min_x, x.min_y, x.max_x, x.max_y),
                std::tie(y.area_px, y.peak, y.saturated_px, y.min_x, y.min_y, y.max_x, y.max_y));
    }
  }
}

TEST(DebugImageMessage, BlockMeansAndFullResolutionCentroids) {
  // 5 x 4 image, downsample 2: the fifth column is a partial block and is dropped.
  Image image(5, 4);
  for (int y = 0; y < 4; ++y) {
    for (int x = 0; x < 5; ++x) image.row(y)[x] = static_cast<std::uint8_t>(10 * x + y);
  }
  Blob blob;
  blob.centroid_px = Vec2(3.25, 1.5);
  debug_image_t built;
  toDebugImage(image.view(), 1, 2, std::span<const Blob>(&blob, 1), kFrame, built);
  const debug_image_t m = roundTrip(built);
  EXPECT_EQ(m.camera, 1);
  EXPECT_EQ(m.width, 2);
  EXPECT_EQ(m.height, 2);
  EXPECT_EQ(m.downsample, 2);
  ASSERT_EQ(m.data_size, 4);
  // Block (0,0): x 0..1, y 0..1 → (0 + 1 + 10 + 11) / 4 = 5 (integer mean).
  EXPECT_EQ(m.data, (std::vector<std::uint8_t>{5, 25, 7, 27}));
  ASSERT_EQ(m.blob_count, 1);
  EXPECT_EQ(m.blob_u_px[0], 3.25f);
  EXPECT_EQ(m.blob_v_px[0], 1.5f);
}

}  // namespace
}  // namespace fingertrack
