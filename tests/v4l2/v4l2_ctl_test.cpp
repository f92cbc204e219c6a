// Proves the device model honest: the real v4l2-ctl (v4l-utils) streams from it through the
// LD_PRELOAD shim, and what it writes to disk is byte for byte what the model generated.
#include <gtest/gtest.h>
#include <linux/videodev2.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "device_model.hpp"

namespace fingertrack {
namespace {

std::string readFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::filesystem::path scratch(std::string name) {
  std::replace(name.begin(), name.end(), '/', '_');
  const char* tmp = std::getenv("TMPDIR");
  const std::filesystem::path dir = std::filesystem::path(tmp != nullptr ? tmp : "/tmp") /
                                    ("v4l2_ctl_test_" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

struct CtlRun {
  int exit_code = -1;
  std::string output;
};

// v4l2-ctl under the shim; `environment` configures the model ("FTMODEL_FORMAT=YUYV ...").
CtlRun runV4l2Ctl(const std::filesystem::path& dir, const std::string& environment,
               const std::string& arguments) {
  const std::filesystem::path log = dir / "v4l2-ctl.log";
  const std::string command = "env LD_PRELOAD=" FTMODEL_PRELOAD " " + environment +
                              " " V4L2_CTL " -d /dev/video-ftmodel0 " + arguments + " > " +
                              log.string() + " 2>&1";
  const int status = std::system(command.c_str());
  CtlRun run;
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  run.output = readFile(log);
  return run;
}

struct StreamCase {
  const char* format;
  std::uint32_t fourcc;
  int width_px;
  int height_px;
  std::uint32_t line_padding_bytes;
  const char* gap;  // FTMODEL_GAP or ""
  int unplug_after = -1;  // FTMODEL_UNPLUG_AFTER: v4l2-ctl gets ENODEV after that many frames
};

class V4l2CtlStreams : public ::testing::TestWithParam<StreamCase> {};

TEST_P(V4l2CtlStreams, FileHoldsExactlyTheModelsFrames) {
  const StreamCase& c = GetParam();
  const auto dir = scratch(::testing::UnitTest::GetInstance()->current_test_info()->name());
  const std::filesystem::path out = dir / "stream.raw";
  constexpr int kFrames = 9;
  std::string environment = std::string("FTMODEL_FORMAT=") + c.format +
                            " FTMODEL_WIDTH=" + std::to_string(c.width_px) +
                            " FTMODEL_HEIGHT=" + std::to_string(c.height_px) +
                            " FTMODEL_LINE_PADDING=" + std::to_string(c.line_padding_bytes);
  if (c.gap[0] != '\0') environment += std::string(" FTMODEL_GAP=") + c.gap;
  if (c.unplug_after >= 0) environment += " FTMODEL_UNPLUG_AFTER=" + std::to_string(c.unplug_after);
  const CtlRun run = runV4l2Ctl(dir, environment,
                             "--verbose --stream-mmap=4 --stream-count=" + std::to_string(kFrames) +
                                 " --stream-to=" + out.string());
  ASSERT_EQ(run.exit_code, 0) << run.output;
  ASSERT_TRUE(std::filesystem::exists(out)) << "v4l2-ctl wrote nothing:\n" << run.output;

  // The sequence numbers v4l2-ctl printed for each dequeued buffer.
  std::vector<std::uint32_t> sequences;
  const std::regex dqbuf(R"(cap dqbuf: \d+ seq:\s+(\d+))");
  for (auto it = std::sregex_iterator(run.output.begin(), run.output.end(), dqbuf);
       it != std::sregex_iterator(); ++it) {
    sequences.push_back(static_cast<std::uint32_t>(std::stoul((*it)[1])));
  }
  std::vector<std::uint32_t> expected_sequences;
  for (std::uint32_t k = 0; k < kFrames; ++k) expected_sequences.push_back(k);
  if (c.gap[0] != '\0') {  // "3:2": the fourth frame onwards two numbers later
    for (std::uint32_t k = 3; k < kFrames; ++k) expected_sequences[k] += 2;
  }
  // Unplugged, the stream ends early: the frames before it are all there, nothing else.
  if (c.unplug_after >= 0) expected_sequences.resize(static_cast<std::size_t>(c.unplug_after));
  const std::size_t frame_count = expected_sequences.size();
  ASSERT_EQ(sequences, expected_sequences) << run.output;

  const std::size_t bytes_per_line =
      static_cast<std::size_t>(c.width_px * test::modelBytesPerPixel(c.fourcc)) +
      c.line_padding_bytes;
  const std::size_t frame_bytes = bytes_per_line * static_cast<std::size_t>(c.height_px);
  std::string expected(frame_bytes * frame_count, '\0');
  for (std::size_t k = 0; k < frame_count; ++k) {
    test::renderFrame(expected_sequences[k], c.fourcc, c.width_px,
                      c.height_px, bytes_per_line,
                      reinterpret_cast<std::uint8_t*>(expected.data()) + frame_bytes * k);
  }
  const std::string written = readFile(out);
  ASSERT_EQ(written.size(), expected.size())
      << "frames written: " << static_cast<double>(written.size()) / static_cast<double>(frame_bytes);
  EXPECT_TRUE(written == expected) << "streamed bytes differ from the model's frames";
  std::filesystem::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(
    V4l2Ctl, V4l2CtlStreams,
    ::testing::Values(StreamCase{"GREY", V4L2_PIX_FMT_GREY, 64, 48, 0, ""},
                      StreamCase{"Y16", V4L2_PIX_FMT_Y16, 80, 60, 0, ""},
                      StreamCase{"YUYV", V4L2_PIX_FMT_YUYV, 64, 48, 0, ""},
                      StreamCase{"YUYV", V4L2_PIX_FMT_YUYV, 64, 48, 8, ""},
                      StreamCase{"GREY", V4L2_PIX_FMT_GREY, 64, 48, 0, "3:2"},
                      StreamCase{"GREY", V4L2_PIX_FMT_GREY, 64, 48, 0, "", 3}),
    [](const ::testing::TestParamInfo<StreamCase>& param_info) {
      const StreamCase& c = param_info.param;
      return std::string(c.format) + "_" + std::to_string(c.width_px) + "x" +
             std::to_string(c.height_px) + "_padding" + std::to_string(c.line_padding_bytes) +
             (c.gap[0] != '\0' ? "_gap" : "") +
             (c.unplug_after >= 0 ? "_unplug" + std::to_string(c.unplug_after) : "");
    });

TEST(V4l2Ctl, ListsTheModelsFormatsAndSize) {
  const auto dir = scratch("list");
  const CtlRun run = runV4l2Ctl(dir, "FTMODEL_WIDTH=96 FTMODEL_HEIGHT=72", "--list-formats-ext");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  for (const char* expected : {"'GREY'", "'Y16 '", "'YUYV'", "96x72"}) {
    EXPECT_NE(run.output.find(expected), std::string::npos) << expected << " in\n" << run.output;
  }
  std::filesystem::remove_all(dir);
}

TEST(V4l2Ctl, ReportsTheModelsFormat) {
  const auto dir = scratch("get");
  const CtlRun run = runV4l2Ctl(dir, "FTMODEL_FORMAT=Y16 FTMODEL_WIDTH=80 FTMODEL_HEIGHT=60",
                             "--get-fmt-video");
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_NE(run.output.find("80/60"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("'Y16 '"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("Bytes per Line    : 160"), std::string::npos) << run.output;
  std::filesystem::remove_all(dir);
}

// FTMODEL_PAUSE stalls one device: v4l2-ctl sees the frames after the pause one interval plus
// the pause apart (the model's timestamps are its schedule, so the deltas are exact) with no
// sequence gap, and the device that is not paused keeps its rate.
TEST(V4l2Ctl, PausedDeviceDeliversThePauseLateWithoutASequenceGap) {
  const auto dir = scratch("pause");
  for (const char* device : {"0", "1"}) {
    SCOPED_TRACE(std::string("/dev/video-ftmodel") + device);
    const CtlRun run = runV4l2Ctl(dir, std::string("FTMODEL_INTERVAL_US=10000 FTMODEL_PAUSE=") + device + ":3:200",
                                  "--verbose --stream-mmap=4 --stream-count=6 --stream-to=/dev/null");
    ASSERT_EQ(run.exit_code, 0) << run.output;
    std::vector<std::string> sequences, deltas;
    const std::regex dqbuf(R"(cap dqbuf: \d+ seq:\s+(\d+))"), delta(R"(delta: ([0-9.]+) ms)");
    for (auto it = std::sregex_iterator(run.output.begin(), run.output.end(), dqbuf);
         it != std::sregex_iterator(); ++it)
      sequences.push_back((*it)[1]);
    for (auto it = std::sregex_iterator(run.output.begin(), run.output.end(), delta);
         it != std::sregex_iterator(); ++it)
      deltas.push_back((*it)[1]);
    EXPECT_EQ(sequences, (std::vector<std::string>{"0", "1", "2", "3", "4", "5"})) << run.output;
    // runV4l2Ctl streams /dev/video-ftmodel0: only FTMODEL_PAUSE=0 pauses what it reads.
    const std::vector<std::string> paused{"10.000", "10.000", "210.000", "10.000", "10.000"};
    const std::vector<std::string> steady{"10.000", "10.000", "10.000", "10.000", "10.000"};
    EXPECT_EQ(deltas, device[0] == '0' ? paused : steady) << run.output;
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace fingertrack
