#pragma once
// Shared by the publish tests: deterministic tracker steps, a raw LCM subscriber and the
// re-execution of a test inside a private network namespace (tests/publish/netns_run.sh).
#include <gtest/gtest.h>
#include <lcm/lcm.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "fingertrack/model/glove.hpp"
#include "fingertrack/pipeline/tracker.hpp"

namespace fingertrack::test {

inline GloveModel sampleGlove() {
  GloveModel glove;
  glove.glove_id = 3;
  glove.handedness = Handedness::kLeft;
  return glove;
}

/// A tracking step whose every published field differs from frame to frame.
inline TrackStep sampleStep(int i) {
  const double s = static_cast<double>(i);
  TrackStep step;
  FilterOutput& f = step.filter;
  f.t = 1'000'000'000 + static_cast<TimeNs>(i) * 8'333'333;
  f.state = i % 7 == 6 ? TrackingState::kPredicting : TrackingState::kTracking;
  Pose3 T_world_base = Pose3::Identity();
  T_world_base.linear() =
      Eigen::AngleAxisd(0.3 + 0.01 * s, Vec3(0.2, -0.5, 1.0).normalized()).toRotationMatrix();
  T_world_base.translation() = Vec3(0.10 + 0.001 * s, -0.05, 0.02 + 0.0005 * s);
  f.pose = {T_world_base, 0.4 + 0.002 * s, 0.25 + 0.001 * s};
  const GloveModel glove = sampleGlove();
  f.tip = tipPose(glove, f.pose);
  f.markers = markerPositions(glove, f.pose);
  f.velocity = Vec3(0.1, -0.2, 0.01 * s);
  f.angular_velocity = Vec3(0.5, 0.02 * s, -1.0);
  f.alpha_rate = 0.1;
  f.marker_visible = {true, i % 2 == 0, true, i % 3 != 0};
  Mat3 a;
  a << 1.0, 0.1, 0.0, 0.2, 1.5, 0.1, 0.0, 0.3, 2.0 + 0.01 * s;
  f.tip_position_covariance = 1e-8 * a * a.transpose();
  f.orientation_covariance = 1e-4 * a.transpose() * a;
  f.predicted_t = f.t + 50'000'000;
  f.predicted_pose = f.pose;
  f.predicted_pose.T_world_base.translation() += 0.05 * f.velocity;
  f.predicted_pose.alpha += 0.005;
  f.predicted_tip = tipPose(glove, f.predicted_pose);
  step.grab.grabbing = i % 10 >= 5;
  step.grab.strength = static_cast<double>(i % 10) / 9.0;
  if (i % 10 == 5 || (i % 10 == 0 && i > 0)) {
    step.grab.event.type = i % 10 == 5 ? GrabEventType::kGrab : GrabEventType::kRelease;
    step.grab.event.t_ns = f.t;
    step.grab.event.tip_position = f.tip.translation();
  }
  return step;
}

/// Collects every message of one channel, as received bytes, in arrival order, on a thread of
/// its own from construction on (LCM's receive buffers would overflow if nobody read them while
/// a burst is published).
class RawSubscriber {
 public:
  RawSubscriber(const std::string& url, const std::string& channel) {
    lcm_ = lcm_create(url.c_str());
    if (lcm_ == nullptr) {
      ADD_FAILURE() << "lcm_create(" << url << ") failed";
      return;
    }
    subscription_ = lcm_subscribe(lcm_, channel.c_str(), &RawSubscriber::onMessage, this);
    // LCM drops beyond 30 queued messages by default.
    if (subscription_ != nullptr) lcm_subscription_set_queue_capacity(subscription_, 0);
    thread_ = std::thread([this] {
      while (!stop_) lcm_handle_timeout(lcm_, 20);
    });
  }
  ~RawSubscriber() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (lcm_ != nullptr) lcm_destroy(lcm_);
  }
  RawSubscriber(const RawSubscriber&) = delete;
  RawSubscriber& operator=(const RawSubscriber&) = delete;

  bool ok() const { return lcm_ != nullptr && subscription_ != nullptr; }

  /// Waits until `count` messages have arrived or none arrived for idle_ms (a hang guard, not a
  /// timing assertion); then returns every message received so far.
  std::vector<std::vector<std::uint8_t>> receive(size_t count, int idle_ms = 5000) {
    using Clock = std::chrono::steady_clock;
    std::unique_lock lock(mutex_);
    size_t seen = messages_.size();
    Clock::time_point last_progress = Clock::now();
    while (messages_.size() < count) {
      // Condition variables may wake spuriously: only the clock decides that nothing came.
      arrived_.wait_for(lock, std::chrono::milliseconds(20));
      if (messages_.size() != seen) {
        seen = messages_.size();
        last_progress = Clock::now();
      } else if (Clock::now() - last_progress > std::chrono::milliseconds(idle_ms)) {
        break;
      }
    }
    return messages_;
  }

 private:
  static void onMessage(const lcm_recv_buf_t* buffer, const char*, void* user) {
    auto* self = static_cast<RawSubscriber*>(user);
    const auto* data = static_cast<const std::uint8_t*>(buffer->data);
    {
      std::lock_guard lock(self->mutex_);
      self->messages_.emplace_back(data, data + buffer->data_size);
    }
    self->arrived_.notify_all();
  }

  lcm_t* lcm_ = nullptr;
  lcm_subscription_t* subscription_ = nullptr;
  std::mutex mutex_;
  std::condition_variable arrived_;
  std::vector<std::vector<std::uint8_t>> messages_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

template <class Message>
std::vector<std::uint8_t> encoded(const Message& message) {
  std::vector<std::uint8_t> bytes(static_cast<size_t>(message.getEncodedSize()));
  EXPECT_EQ(message.encode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  return bytes;
}

inline bool insidePrivateNetns() { return std::getenv("FT_NETNS") != nullptr; }

/// Runs the current test again in a private network namespace through netns_run.sh and checks
/// that exactly this one test ran there and passed.
inline void rerunCurrentTestInPrivateNetns() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  const std::string filter = std::string(info->test_suite_name()) + "." + info->name();
  std::array<char, 4096> self{};
  const ssize_t length = readlink("/proc/self/exe", self.data(), self.size() - 1);
  ASSERT_GT(length, 0) << "cannot read /proc/self/exe";
  const std::string command = std::string(FT_SOURCE_DIR) + "/tests/publish/netns_run.sh " +
                              self.data() + " --gtest_filter=" + filter + " 2>&1";
  FILE* child = popen(command.c_str(), "r");
  ASSERT_NE(child, nullptr) << "cannot start " << command;
  std::string output;
  std::array<char, 4096> chunk{};
  while (fgets(chunk.data(), static_cast<int>(chunk.size()), child) != nullptr) output += chunk.data();
  const int status = pclose(child);
  EXPECT_EQ(status, 0) << "in the private network namespace:\n" << output;
  EXPECT_NE(output.find("[  PASSED  ] 1 test."), std::string::npos)
      << "the test did not run in the namespace:\n" << output;
}

}  // namespace fingertrack::test

/// First statement of a test that needs LCM multicast: outside a namespace it re-executes
/// itself inside a fresh one and returns; inside it runs the rest of the test.
#define FT_RUN_IN_PRIVATE_NETNS()                                  \
  do {                                                             \
    if (!::fingertrack::test::insidePrivateNetns()) {              \
      ::fingertrack::test::rerunCurrentTestInPrivateNetns();       \
      return;                                                      \
    }                                                              \
  } while (false)
