// LcmPublisher over real UDP multicast, each test in a private network namespace of its own
// (FT_RUN_IN_PRIVATE_NETNS re-executes the test there through netns_run.sh).
#include "fingertrack/publish/lcm_publisher.hpp"

#include <gtest/gtest.h>
#include <lcm/eventlog.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/publish/messages.hpp"
#include "publish_test_support.hpp"

extern char** environ;

namespace fingertrack {
namespace {

using test::encoded;
using test::RawSubscriber;

constexpr int kPoses = 300;
// The publisher's group with a receive buffer for a whole burst (the kernel default of 208 KiB
// holds fewer than a hundred packets).
constexpr const char* kSubscriberUrl = "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304";

/// The pose messages of sampleStep(0 … count−1), frame number i.
std::vector<pose_t> samplePoses(int count) {
  std::vector<pose_t> poses(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i) {
    const TrackStep step = test::sampleStep(i);
    toPose(step, {step.filter.t, 1'700'000'000'000'000'000, i}, test::sampleGlove(),
           poses[static_cast<size_t>(i)]);
  }
  return poses;
}

void publishAll(LcmPublisher& publisher, const std::vector<pose_t>& poses) {
  for (const pose_t& pose : poses) {
    EXPECT_TRUE(publisher.publish(kPoseChannel, pose, monotonicNowNs()));
  }
  publisher.flush();
}

void expectSameBytes(const std::vector<std::vector<std::uint8_t>>& received,
                     const std::vector<pose_t>& sent) {
  ASSERT_EQ(received.size(), sent.size());
  for (size_t i = 0; i < sent.size(); ++i) {
    ASSERT_EQ(received[i], encoded(sent[i])) << "message " << i;
  }
}

TEST(LcmPublisher, BadUrlIsAnInputError) {
  try {
    LcmPublisher publisher({.url = "nosuchprovider://nowhere"});
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "--lcm-url");
    EXPECT_EQ(e.key(), "lcm_url");
    EXPECT_EQ(e.value(), "nosuchprovider://nowhere");
  }
  EXPECT_THROW(LcmPublisher({.queue_capacity = 0}), InputError);
}

TEST(LcmPublisher, ThreadedPublisherDeliversEveryPoseInOrderBitIdentical) {
  FT_RUN_IN_PRIVATE_NETNS();
  RawSubscriber subscriber(kSubscriberUrl, kPoseChannel);
  ASSERT_TRUE(subscriber.ok());
  const std::vector<pose_t> poses = samplePoses(kPoses);
  // Room for all: nothing may be dropped here.
  LcmPublisher publisher({.queue_capacity = kPoses});
  publishAll(publisher, poses);
  expectSameBytes(subscriber.receive(poses.size()), poses);
  const PublisherStats stats = publisher.stats();
  EXPECT_EQ(stats.published, kPoses);
  EXPECT_EQ(stats.dropped, 0);
  EXPECT_EQ(stats.failed, 0);
  EXPECT_EQ(stats.latency_samples, kPoses);
  EXPECT_GT(stats.latency_p50_us, 0.0);
  EXPECT_GE(stats.latency_p99_us, stats.latency_p50_us);
  // For the record, not asserted: a burst measures queueing more than the network.
  std::printf("burst of %d poses: pair complete -> lcm_publish returned p50 %.1f us, p99 %.1f us\n",
              kPoses, stats.latency_p50_us, stats.latency_p99_us);
}

TEST(LcmPublisher, SynchronousPublisherSendsTheSameBytes) {
  FT_RUN_IN_PRIVATE_NETNS();
  RawSubscriber subscriber(kSubscriberUrl, kPoseChannel);
  ASSERT_TRUE(subscriber.ok());
  const std::vector<pose_t> poses = samplePoses(kPoses);
  LcmPublisher publisher({.threaded = false});
  publishAll(publisher, poses);
  // Synchronous: every message has left before publish() returned.
  EXPECT_EQ(publisher.stats().published, kPoses);
  std::printf("synchronous: encode + lcm_publish p50 %.1f us, p99 %.1f us\n",
              publisher.stats().latency_p50_us, publisher.stats().latency_p99_us);
  expectSameBytes(subscriber.receive(poses.size()), poses);
}

TEST(LcmPublisher, FullQueueDropsTheOldestAndKeepsTheNewest) {
  FT_RUN_IN_PRIVATE_NETNS();
  RawSubscriber subscriber(kSubscriberUrl, kPoseChannel);
  ASSERT_TRUE(subscriber.ok());
  const std::vector<pose_t> poses = samplePoses(kPoses);
  LcmPublisher publisher({.queue_capacity = 1});
  publishAll(publisher, poses);
  const PublisherStats stats = publisher.stats();
  EXPECT_EQ(stats.published + stats.dropped, kPoses);
  std::printf("queue of 1: %lld of %d dropped\n", static_cast<long long>(stats.dropped), kPoses);
  EXPECT_EQ(stats.failed, 0);
  // How many are dropped depends on the scheduler; what arrives does not: a subsequence of what
  // was sent, in order, ending with the newest.
  const auto received = subscriber.receive(static_cast<size_t>(stats.published));
  ASSERT_EQ(received.size(), static_cast<size_t>(stats.published));
  size_t next = 0;
  for (const auto& bytes : received) {
    while (next < poses.size() && encoded(poses[next]) != bytes) ++next;
    ASSERT_LT(next, poses.size()) << "a message that was not sent, or out of order";
    ++next;
  }
  EXPECT_EQ(received.back(), encoded(poses.back()));
}

TEST(LcmPublisher, EveryMessageTypeGoesOut) {
  FT_RUN_IN_PRIVATE_NETNS();
  RawSubscriber grabs(kSubscriberUrl, kGrabChannel);
  RawSubscriber statuses(kSubscriberUrl, kStatusChannel);
  RawSubscriber images(kSubscriberUrl, kDebugImageChannel);
  ASSERT_TRUE(grabs.ok() && statuses.ok() && images.ok());
  LcmPublisher publisher({.initial_message_bytes = 64});
  grab_event_t grab;
  ASSERT_TRUE(toGrabEvent(test::sampleStep(5), {}, test::sampleGlove(), grab));
  TrackerStatus tracker_status;
  tracker_status.source = "test";
  tracker_status.cameras.resize(2);
  status_t status;
  toStatus(tracker_status, status);
  // Larger than the initial buffers: they grow.
  Image image(640, 480, 7);
  debug_image_t debug;
  toDebugImage(image.view(), 0, 1, {}, {}, debug);
  EXPECT_TRUE(publisher.publish(kGrabChannel, grab));
  EXPECT_TRUE(publisher.publish(kStatusChannel, status));
  EXPECT_TRUE(publisher.publish(kDebugImageChannel, debug));
  EXPECT_FALSE(publisher.publish(std::string(100, 'X').c_str(), grab));
  publisher.flush();
  EXPECT_EQ(grabs.receive(1), std::vector<std::vector<std::uint8_t>>{encoded(grab)});
  EXPECT_EQ(statuses.receive(1), std::vector<std::vector<std::uint8_t>>{encoded(status)});
  EXPECT_EQ(images.receive(1), std::vector<std::vector<std::uint8_t>>{encoded(debug)});
  EXPECT_EQ(publisher.stats().failed, 1);
  EXPECT_EQ(publisher.stats().latency_samples, 0);
}

/// A child process of the test, stopped and reaped by the test.
class Child {
 public:
  explicit Child(std::vector<std::string> argv) {
    std::vector<char*> args;
    for (std::string& a : argv) args.push_back(a.data());
    args.push_back(nullptr);
    if (posix_spawnp(&pid_, args[0], nullptr, nullptr, args.data(), environ) != 0) pid_ = -1;
  }
  ~Child() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  bool started() const { return pid_ > 0; }
  /// Exit status (or −signal).
  int wait() {
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
  }
  int interrupt() {
    kill(pid_, SIGINT);
    return wait();
  }

 private:
  pid_t pid_ = -1;
};

/// The events of an LCM log file on `channel`, in file order.
std::vector<std::vector<std::uint8_t>> loggedEvents(const std::string& path, const std::string& channel) {
  std::vector<std::vector<std::uint8_t>> events;
  lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "r");
  if (log == nullptr) return events;
  while (lcm_eventlog_event_t* event = lcm_eventlog_read_next_event(log)) {
    if (channel == event->channel) {
      const auto* data = static_cast<const std::uint8_t*>(event->data);
      events.emplace_back(data, data + event->datalen);
    }
    lcm_eventlog_free_event(event);
  }
  lcm_eventlog_destroy(log);
  return events;
}

TEST(LcmPublisher, LcmLoggerRecordsAndLogplayerReplaysTheSameBytes) {
  FT_RUN_IN_PRIVATE_NETNS();
  const std::string log_path =
      (std::filesystem::temp_directory_path() / ("publish_logger_" + std::to_string(getpid()) + ".lcmlog"))
          .string();
  std::filesystem::remove(log_path);
  const std::vector<pose_t> poses = samplePoses(kPoses);
  LcmPublisher publisher({.threaded = false});
  {
    Child logger({"lcm-logger", "-q", "-f", "--flush-interval=10",
                  std::string("--lcm-url=") + kSubscriberUrl, log_path});
    ASSERT_TRUE(logger.started()) << "cannot start lcm-logger";
    // The logger subscribes some time after it starts: probe until it has written a probe.
    const grab_event_t probe{};
    for (int attempt = 0; loggedEvents(log_path, "PROBE").empty(); ++attempt) {
      ASSERT_LT(attempt, 1000) << "lcm-logger recorded nothing";
      publisher.publish("PROBE", probe);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    // At a tracker's pace, not as one burst: lcm-logger 1.3.1 keeps LCM's default subscription
    // queue of 30 messages and loses the rest of a burst.
    for (const pose_t& pose : poses) {
      EXPECT_TRUE(publisher.publish(kPoseChannel, pose));
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    for (int attempt = 0; loggedEvents(log_path, kPoseChannel).size() < poses.size(); ++attempt) {
      ASSERT_LT(attempt, 1000) << "lcm-logger recorded " << loggedEvents(log_path, kPoseChannel).size();
      // lcm-logger flushes its file only when an event arrives after the flush interval.
      publisher.publish("PROBE", probe);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    EXPECT_EQ(logger.interrupt(), 0);
  }
  const std::vector<std::vector<std::uint8_t>> logged = loggedEvents(log_path, kPoseChannel);
  expectSameBytes(logged, poses);

  RawSubscriber subscriber(kSubscriberUrl, kPoseChannel);
  ASSERT_TRUE(subscriber.ok());
  Child player({"lcm-logplayer", std::string("--lcm-url=") + kSubscriberUrl, log_path});
  ASSERT_TRUE(player.started()) << "cannot start lcm-logplayer";
  expectSameBytes(subscriber.receive(poses.size()), poses);
  EXPECT_EQ(player.wait(), 0);
  std::filesystem::remove(log_path);
}

}  // namespace
}  // namespace fingertrack
