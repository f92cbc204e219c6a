// The C++ end of the end-to-end test (e2e_lcm_run.sh). Not a ctest test of its own: the script
// runs one test at a time (--gtest_filter) with
//   FT_E2E_REPLAY     the replay directory the daemon runs on
//   FT_E2E_REFERENCE  the LCM log of what the in-process pipeline publishes on that replay
//   FT_E2E_URL        the udpm URL to listen on (E2eLcm only)
//   FT_E2E_READY      a file written once every channel is subscribed (E2eLcm only)
// E2eLcmReference runs the library's pipeline on the replay and writes the reference log (also
// the Python subscriber's and lcm-logger's reference); E2eLcm receives what fingertrackd
// publishes, live and again from lcm-logplayer, and checks it against that log bit for bit,
// against truth.csv (accuracy), and the status counters.
#include <gtest/gtest.h>
#include <lcm/eventlog.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/model/glove.hpp"
#include "fingertrack/publish/messages.hpp"
#include "fingertrack/sources/replay_source.hpp"
#include "publish_test_support.hpp"

namespace fingertrack {
namespace {

using Bytes = std::vector<std::uint8_t>;

std::string requiredEnv(const char* name) {
  const char* value = std::getenv(name);
  if (value == nullptr) ADD_FAILURE() << name << " is not set (run through e2e_lcm_run.sh)";
  return value ? value : "";
}

struct TruthRow {
  TimeNs t_ns = 0;
  Vec3 tip = Vec3::Zero();
};

/// truth.csv (docs/simulator.md), by frame index.
std::vector<TruthRow> readTruth(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  if (!std::getline(in, line)) ADD_FAILURE() << "cannot read " << path;
  std::vector<std::string> header;
  std::stringstream names(line);
  for (std::string name; std::getline(names, name, ',');) header.push_back(name);
  const auto column = [&](const std::string& name) {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return i;
    ADD_FAILURE() << path << " has no column " << name;
    return std::size_t{0};
  };
  const std::size_t index = column("index"), t_ns = column("t_ns"), tip_x = column("tip_x");
  std::vector<TruthRow> rows;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::stringstream fields(line);
    for (std::string cell; std::getline(fields, cell, ',');) cells.push_back(cell);
    if (cells.size() != header.size()) {
      ADD_FAILURE() << path << ": short line " << line;
      break;
    }
    EXPECT_EQ(std::stoll(cells[index]), static_cast<long long>(rows.size()));
    rows.push_back({std::stoll(cells[t_ns]),
                    Vec3(std::stod(cells[tip_x]), std::stod(cells[tip_x + 1]), std::stod(cells[tip_x + 2]))});
  }
  return rows;
}

/// What the library computes on the replay, as the daemon publishes it.
struct InProcess {
  std::vector<Bytes> poses, predicted, grabs;
};

InProcess runInProcess(const std::string& dir) {
  const GloveModel glove = loadGlove(dir + "/glove.yaml");
  Tracker tracker(loadStereoCalibration(dir + "/calibration.yaml"), glove);
  ReplaySource source(dir);
  source.start();
  InProcess out;
  CameraFrame frames[2];
  pose_t pose{}, pose_ahead{};
  grab_event_t grab{};
  while (source.camera(0).grab(frames[0], 0) == GrabStatus::kFrame) {
    EXPECT_EQ(source.camera(1).grab(frames[1], 0), GrabStatus::kFrame);
    const ImageView views[2] = {frames[0].image.view(), frames[1].image.view()};
    const TrackStep& step = tracker.process(frames[0].t_ns, views);
    const FrameMetadata frame{frames[0].t_ns, source.wallOffsetNs(), frames[0].sequence};
    toPose(step, frame, glove, pose);
    toPredictedPose(step, frame, glove, pose_ahead);
    out.poses.push_back(test::encoded(pose));
    out.predicted.push_back(test::encoded(pose_ahead));
    if (toGrabEvent(step, frame, glove, grab)) out.grabs.push_back(test::encoded(grab));
  }
  return out;
}

void writeChannel(lcm_eventlog_t* log, const char* channel, const std::vector<Bytes>& messages) {
  for (const Bytes& message : messages) {
    lcm_eventlog_event_t event{};
    event.channellen = static_cast<std::int32_t>(std::strlen(channel));
    event.channel = const_cast<char*>(channel);
    event.datalen = static_cast<std::int32_t>(message.size());
    event.data = const_cast<std::uint8_t*>(message.data());
    EXPECT_EQ(lcm_eventlog_write_event(log, &event), 0);
  }
}

void writeLog(const std::string& path, const InProcess& messages) {
  lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "w");
  ASSERT_NE(log, nullptr) << "cannot write " << path;
  writeChannel(log, kPoseChannel, messages.poses);
  writeChannel(log, kPredictedPoseChannel, messages.predicted);
  writeChannel(log, kGrabChannel, messages.grabs);
  lcm_eventlog_destroy(log);
}

InProcess readLog(const std::string& path) {
  InProcess messages;
  lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "r");
  if (log == nullptr) ADD_FAILURE() << "cannot read " << path;
  while (log != nullptr) {
    lcm_eventlog_event_t* event = lcm_eventlog_read_next_event(log);
    if (event == nullptr) break;
    const std::string channel(event->channel, static_cast<std::size_t>(event->channellen));
    const auto* data = static_cast<const std::uint8_t*>(event->data);
    if (channel == kPoseChannel)
      messages.poses.emplace_back(data, data + event->datalen);
    else if (channel == kPredictedPoseChannel)
      messages.predicted.emplace_back(data, data + event->datalen);
    else if (channel == kGrabChannel)
      messages.grabs.emplace_back(data, data + event->datalen);
    else
      ADD_FAILURE() << path << ": unexpected channel " << channel;
    lcm_eventlog_free_event(event);
  }
  if (log != nullptr) lcm_eventlog_destroy(log);
  return messages;
}

template <class Message>
Message decoded(const Bytes& bytes) {
  Message message;
  EXPECT_EQ(message.decode(bytes.data(), 0, static_cast<int>(bytes.size())), static_cast<int>(bytes.size()));
  return message;
}

/// Status messages up to the daemon's last one, which it sends after the end of the data with
/// every frame set counted (a hang guard of 10 s per message, not a timing assertion).
std::vector<status_t> receiveStatusUntilFinal(test::RawSubscriber& subscriber, std::int64_t frame_sets) {
  std::vector<status_t> statuses;
  while (statuses.empty() || statuses.back().pairs_made < frame_sets) {
    const std::vector<Bytes> received = subscriber.receive(statuses.size() + 1, 10'000);
    if (received.size() <= statuses.size()) break;
    for (std::size_t i = statuses.size(); i < received.size(); ++i)
      statuses.push_back(decoded<status_t>(received[i]));
  }
  return statuses;
}

TEST(E2eLcmReference, InProcessPipelineOnTheReplay) {
  const std::string dir = requiredEnv("FT_E2E_REPLAY");
  const std::string reference = requiredEnv("FT_E2E_REFERENCE");
  ASSERT_FALSE(dir.empty() || reference.empty());
  const InProcess messages = runInProcess(dir);
  EXPECT_EQ(messages.poses.size(), readTruth(dir + "/truth.csv").size());
  writeLog(reference, messages);
}

TEST(E2eLcm, ReceivesExactlyTheInProcessPipelineCloseToTheTruth) {
  ASSERT_TRUE(test::insidePrivateNetns()) << "run inside tests/publish/netns_run.sh";
  const std::string url = requiredEnv("FT_E2E_URL");
  const std::string dir = requiredEnv("FT_E2E_REPLAY");
  const std::string reference = requiredEnv("FT_E2E_REFERENCE");
  const std::string ready = requiredEnv("FT_E2E_READY");
  ASSERT_FALSE(url.empty() || dir.empty() || reference.empty() || ready.empty());
  const std::vector<TruthRow> truth = readTruth(dir + "/truth.csv");
  ASSERT_GT(truth.size(), 0u);
  const std::size_t n = truth.size();

  test::RawSubscriber poses(url, kPoseChannel), predicted(url, kPredictedPoseChannel),
      grabs(url, kGrabChannel), statuses(url, kStatusChannel);
  ASSERT_TRUE(poses.ok() && predicted.ok() && grabs.ok() && statuses.ok());
  std::ofstream(ready) << "subscribed\n";

  // Hang guards, not timing assertions: the daemon starts once the ready file is there.
  const std::vector<Bytes> got_poses = poses.receive(n, 30'000);
  const std::vector<Bytes> got_predicted = predicted.receive(n, 30'000);
  const std::vector<status_t> got_status = receiveStatusUntilFinal(statuses, static_cast<std::int64_t>(n));
  ASSERT_EQ(got_poses.size(), n) << "poses lost";
  ASSERT_EQ(got_predicted.size(), n) << "predicted poses lost";

  const InProcess expected = readLog(reference);
  ASSERT_EQ(expected.poses.size(), n);
  // Every grab event was sent before the final status that has already arrived.
  const std::vector<Bytes> got_grabs = grabs.receive(expected.grabs.size(), 2'000);
  double error_sq = 0.0;
  std::size_t tracked = 0;
  for (std::size_t i = 0; i < n; ++i) {
    ASSERT_EQ(got_poses[i], expected.poses[i]) << "pose " << i;
    ASSERT_EQ(got_predicted[i], expected.predicted[i]) << "predicted pose " << i;
    const pose_t pose = decoded<pose_t>(got_poses[i]);
    EXPECT_EQ(pose.sequence, static_cast<std::int64_t>(i));
    EXPECT_EQ(pose.utime, truth[i].t_ns / 1000) << "pose " << i;
    if (pose.tracking_state != pose_t::TRACKING) continue;
    const Vec3 tip(pose.tip_position[0], pose.tip_position[1], pose.tip_position[2]);
    error_sq += (tip - truth[i].tip).squaredNorm();
    ++tracked;
  }
  EXPECT_EQ(got_grabs, expected.grabs);
  EXPECT_GT(tracked, n * 9 / 10);
  const double rmse_mm = 1e3 * std::sqrt(error_sq / static_cast<double>(tracked));
  std::printf("e2e C++ subscriber: %zu poses, %zu predicted, %zu grab events, %zu status; "
              "%zu tracking, tip RMSE %.4f mm\n",
              got_poses.size(), got_predicted.size(), got_grabs.size(), got_status.size(), tracked, rmse_mm);
  // The benchmark's chess goal (it measures about 0.07 mm).
  EXPECT_LE(rmse_mm, 0.3);

  // Status is not deterministic (timings, when it is sent): only its counts are checked.
  ASSERT_FALSE(got_status.empty());
  std::int64_t pairs = 0;
  for (const status_t& status : got_status) {
    EXPECT_GE(status.pairs_made, pairs) << "pairs_made went back";
    pairs = status.pairs_made;
  }
  const status_t& last = got_status.back();
  const pose_t last_pose = decoded<pose_t>(got_poses.back());
  EXPECT_EQ(last.pairs_made, static_cast<std::int64_t>(n));
  EXPECT_EQ(last.pairs_unpaired, 0);
  EXPECT_EQ(last.source, "replay:" + dir);
  EXPECT_EQ(last.tracking_state, last_pose.tracking_state);
  EXPECT_EQ(last.messages_dropped, 0);
  EXPECT_FALSE(last.desync);
  EXPECT_TRUE(last.calibration_ok);
  ASSERT_EQ(last.camera_count, 2);
  for (int c = 0; c < 2; ++c) {
    EXPECT_EQ(last.frames_received[static_cast<std::size_t>(c)], static_cast<std::int64_t>(n)) << "camera " << c;
    EXPECT_EQ(last.frames_dropped[static_cast<std::size_t>(c)], 0) << "camera " << c;
  }
}

}  // namespace
}  // namespace fingertrack
