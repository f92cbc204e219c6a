#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "../support/temp_dir.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/replay_writer.hpp"
#include "fingertrack/sim/simulator.hpp"
#include "fingertrack/sources/replay_source.hpp"
#include "fingertrack/sources/sim_source.hpp"

namespace fingertrack {
namespace {

namespace fs = std::filesystem;

using test::freshDir;

bool sameImage(const Image& a, const Image& b) {
  return a.width_px == b.width_px && a.height_px == b.height_px && a.pixels == b.pixels;
}

TEST(ReplaySource, DeliversTheRenderedFramesInOrderWithTheirIndexAndTime) {
  const fs::path dir = freshDir("ft_replay_source");
  sim::ScenarioSpec spec = sim::scenarioByName("slow");
  spec.frames = 20;
  sim::Simulator simulator(sim::makeRig(), GloveModel{}, spec);
  sim::writeReplay(dir.string(), simulator, 7, 4);

  ReplaySource source(dir.string());
  ASSERT_EQ(source.cameraCount(), 2);
  EXPECT_FALSE(source.live());
  EXPECT_EQ(source.wallOffsetNs(), 0);
  source.start();
  std::vector<Image> expected;
  sim::FrameTruth truth;
  CameraFrame frame;
  for (int index = 7; index < 11; ++index) {
    simulator.render(index, expected, truth);
    for (CameraIndex c = 0; c < 2; ++c) {
      ASSERT_EQ(source.camera(c).grab(frame, 0), GrabStatus::kFrame);
      EXPECT_EQ(frame.camera, c);
      EXPECT_EQ(frame.sequence, index);
      EXPECT_EQ(frame.t_ns, truth.t_ns);
      EXPECT_TRUE(sameImage(frame.image, expected[static_cast<std::size_t>(c)]));
    }
  }
  EXPECT_EQ(source.camera(0).grab(frame, 0), GrabStatus::kEndOfData);
  EXPECT_EQ(source.camera(0).stats().frames, 4);
  EXPECT_EQ(source.setsDelivered(), 4);
  fs::remove_all(dir);
}

TEST(ReplaySource, RejectsMissingOrMalformedDataNamingFileAndLine) {
  const fs::path dir = freshDir("ft_replay_bad");
  EXPECT_THROW(ReplaySource(dir.string()), InputError);
  fs::create_directories(dir / "left");
  fs::create_directories(dir / "right");
  std::ofstream(dir / "frames.csv") << "index,t_ns\n0,100\n1,x\n";
  try {
    ReplaySource source(dir.string());
    FAIL() << "a malformed line was accepted";
  } catch (const InputError& error) {
    EXPECT_EQ(error.file(), (dir / "frames.csv").string());
    EXPECT_EQ(error.key(), "line 3");
    EXPECT_EQ(error.value(), "1,x");
  }
  std::ofstream(dir / "frames.csv") << "index,t_ns\n0,100\n";
  try {
    ReplaySource source(dir.string());
    FAIL() << "a frame without images was accepted";
  } catch (const InputError& error) {
    EXPECT_EQ(error.key(), "index");
    EXPECT_EQ(error.value(), "0");
  }
  fs::remove_all(dir);
}

TEST(SimSource, LoopsItsPrerenderedRingWhileTheClockRunsOn) {
  SimSourceOptions options;
  options.scenario = "static";
  options.rate = 0.0;
  options.prerender_frames = 3;
  options.max_frames = 7;
  SimSource source(options);
  source.start();
  const double fps = source.simulator().spec().fps;
  std::vector<Image> first_set;
  CameraFrame frame;
  for (std::int64_t set = 0; set < 7; ++set) {
    for (CameraIndex c = 0; c < 2; ++c) {
      ASSERT_EQ(source.camera(c).grab(frame, 0), GrabStatus::kFrame);
      EXPECT_EQ(frame.sequence, set);
      EXPECT_EQ(frame.t_ns, std::llround(static_cast<double>(set) * 1e9 / fps));
      if (set == 0) first_set.push_back(frame.image);
      // Sets 0, 3 and 6 are the same ring entry; 1 and 2 differ from it.
      EXPECT_EQ(sameImage(frame.image, first_set[static_cast<std::size_t>(c)]), set % 3 == 0)
          << "set " << set << " camera " << c;
    }
  }
  EXPECT_EQ(source.camera(0).grab(frame, 0), GrabStatus::kEndOfData);
}

TEST(SimSource, RendersOnTheFlyLikeTheSimulator) {
  SimSourceOptions options;
  options.scenario = "slow";
  options.rate = 0.0;
  options.max_frames = 2;
  options.fps_hz = 60.0;
  SimSource source(options);
  source.start();
  EXPECT_GT(source.wallOffsetNs(), 0);
  sim::ScenarioSpec spec = sim::scenarioByName("slow");
  spec.fps = 60.0;
  sim::Simulator simulator(sim::makeRig(), GloveModel{}, spec);
  std::vector<Image> expected;
  sim::FrameTruth truth;
  CameraFrame frame;
  for (int index = 0; index < 2; ++index) {
    simulator.render(index, expected, truth);
    for (CameraIndex c = 0; c < 2; ++c) {
      ASSERT_EQ(source.camera(c).grab(frame, 0), GrabStatus::kFrame);
      EXPECT_EQ(frame.t_ns, truth.t_ns);
      EXPECT_TRUE(sameImage(frame.image, expected[static_cast<std::size_t>(c)]));
    }
  }
}

TEST(SimSource, RejectsBadOptionsWithKey) {
  SimSourceOptions options;
  options.prerender_frames = -1;
  try {
    SimSource source(options);
    FAIL();
  } catch (const InputError& error) {
    EXPECT_EQ(error.key(), "sim.prerender_frames");
  }
  options = {};
  options.scenario = "juggling";
  EXPECT_THROW(SimSource{options}, InputError);
}

}  // namespace
}  // namespace fingertrack
