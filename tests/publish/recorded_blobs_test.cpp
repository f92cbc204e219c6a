// The recorded blobs reader (RecordedBlobsLog): a log written the way --record writes it reads
// back message for message, and an event whose counts its length cannot hold is refused with one
// InputError line before the generated decoder could allocate what the counts claim. A binary of
// its own (not in the TSan build): the no-allocation tests cap the address space of a child.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/publish/lcm_publisher.hpp"
#include "fingertrack/publish/messages.hpp"
#include "fingertrack/publish/recorded_blobs.hpp"

namespace fingertrack {
namespace {

std::string tempPath(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("ft_recorded_blobs_" + name + ".lcmlog")).string();
}

blobs_t sampleBlobs(int frame) {
  std::vector<std::vector<Blob>> blobs(2);
  for (int c = 0; c < 2; ++c)
    for (int b = 0; b < 3 + c; ++b) {
      Blob blob;
      blob.centroid_px = Vec2(100.5 + frame + b, 200.25 - c);
      blob.weight = 12.0 + b;
      blob.area_px = 9 + b;
      blob.peak = 250;
      blob.min_x = 99 + frame;
      blob.max_x = 102 + frame;
      blob.min_y = 198;
      blob.max_y = 202;
      blob.major_axis_px = 3.5;
      blob.minor_axis_px = 2.5;
      blobs[static_cast<std::size_t>(c)].push_back(blob);
    }
  const std::vector<std::int64_t> sequences{frame, frame + 1};
  blobs_t message;
  toBlobs(FrameMetadata{8'333'333LL * frame, 1'000'000'000'000LL, frame}, blobs, sequences, message);
  return message;
}

std::vector<std::uint8_t> encode(const blobs_t& message) {
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(message.getEncodedSize()));
  EXPECT_EQ(message.encode(bytes.data(), 0, static_cast<int>(bytes.size())), static_cast<int>(bytes.size()));
  return bytes;
}

/// LCM writes big-endian.
void putInt32(std::vector<std::uint8_t>& bytes, std::size_t offset, std::int32_t value) {
  const auto u = static_cast<std::uint32_t>(value);
  for (int i = 0; i < 4; ++i) bytes[offset + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(u >> (24 - 8 * i));
}

// Offsets of the counts in an encoded blobs_t (src/lcmtypes): fingerprint 8, utime 8, t_ns 8,
// sequence 8, camera_count 4; each camera: sequence 8, blob_count 4, then 68 bytes per blob.
constexpr std::size_t kCameraCountOffset = 32;
constexpr std::size_t kFirstBlobCountOffset = 36 + 8;
constexpr std::size_t kBlobBytes = 68;

/// An LCM log of the given events, each (channel, bytes), as lcm's own writer writes them.
void writeLog(const std::string& path, const std::vector<std::pair<std::string, std::vector<std::uint8_t>>>& events) {
  lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "w");
  ASSERT_NE(log, nullptr);
  for (const auto& [channel, bytes] : events) {
    lcm_eventlog_event_t event{};
    event.timestamp = 1;
    event.channellen = static_cast<std::int32_t>(channel.size());
    event.datalen = static_cast<std::int32_t>(bytes.size());
    event.channel = const_cast<char*>(channel.c_str());
    event.data = const_cast<std::uint8_t*>(bytes.data());
    ASSERT_EQ(lcm_eventlog_write_event(log, &event), 0);
  }
  lcm_eventlog_destroy(log);
}

/// The InputError that reading the whole log throws, or a test failure.
InputError readError(const std::string& path) {
  try {
    forEachRecordedBlobs(path, [](const blobs_t&) { return true; });
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << path << " was read without an error";
  return InputError("", "", "", "");
}

TEST(RecordedBlobsLog, ReadsBackWhatThePublisherRecordedSkippingOtherChannels) {
  const std::string path = tempPath("roundtrip");
  std::vector<blobs_t> written;
  {
    LcmPublisherOptions options;
    options.url = "file://" + path + "?mode=w";
    options.threaded = false;
    LcmPublisher publisher(options);
    status_t status;
    toStatus(TrackerStatus{}, status);
    for (int frame = 0; frame < 4; ++frame) {
      written.push_back(sampleBlobs(frame));
      ASSERT_TRUE(publisher.publish(kBlobsChannel, written.back()));
      ASSERT_TRUE(publisher.publish(kStatusChannel, status));
    }
    publisher.flush();
  }
  RecordedBlobsLog log(path);
  blobs_t message;
  for (int frame = 0; frame < 4; ++frame) {
    ASSERT_TRUE(log.next(message)) << frame;
    EXPECT_EQ(log.eventIndex(), 2 * frame);
    EXPECT_EQ(encode(message), encode(written[static_cast<std::size_t>(frame)]));
  }
  EXPECT_FALSE(log.next(message));
  EXPECT_EQ(RecordedBlobsLog(path).checkRemaining(), 4);
  std::filesystem::remove(path);
}

TEST(RecordedBlobsLog, AnEventExactlyAsLongAsItsCountsIsReadOneByteShorterIsRefused) {
  const std::vector<std::uint8_t> whole = encode(sampleBlobs(1));
  std::vector<std::uint8_t> shorter(whole.begin(), whole.end() - 1);
  const std::string path = tempPath("short");
  writeLog(path, {{kBlobsChannel, whole}, {kBlobsChannel, shorter}});
  const InputError error = readError(path);
  EXPECT_EQ(error.file(), path);
  // The last camera's blob_count is the first count the missing byte breaks.
  EXPECT_EQ(error.key(), "event 1: cameras[1].blob_count");
  EXPECT_EQ(error.value(), "4");
  EXPECT_EQ(error.rule(), "needs at least " + std::to_string(whole.size()) + " bytes, the event holds " +
                              std::to_string(shorter.size()));
  std::filesystem::remove(path);
}

TEST(RecordedBlobsLog, NegativeCountsAndAForeignFingerprintAreRefused) {
  std::vector<std::uint8_t> negative_cameras = encode(sampleBlobs(0));
  putInt32(negative_cameras, kCameraCountOffset, -1);
  std::vector<std::uint8_t> negative_blobs = encode(sampleBlobs(0));
  putInt32(negative_blobs, kFirstBlobCountOffset, -5);
  std::vector<std::uint8_t> foreign = encode(sampleBlobs(0));
  foreign[0] ^= 0x40;
  const std::vector<std::uint8_t> stub(10, 0);
  struct Case {
    std::vector<std::uint8_t> bytes;
    std::string key, value, rule;
  };
  const std::vector<Case> cases{
      {negative_cameras, "event 0: camera_count", "-1", "must not be negative"},
      {negative_blobs, "event 0: cameras[0].blob_count", "-5", "must not be negative"},
      {foreign, "event 0: fingerprint", "", "is not fingertrack.blobs_t's"},
      {stub, "event 0: datalen", "10", "needs at least 36 bytes, the event holds 10"},
  };
  for (const Case& c : cases) {
    const std::string path = tempPath("negative");
    writeLog(path, {{kBlobsChannel, c.bytes}});
    const InputError error = readError(path);
    EXPECT_EQ(error.key(), c.key);
    if (!c.value.empty()) {
      EXPECT_EQ(error.value(), c.value);
    }
    EXPECT_EQ(error.rule(), c.rule);
    EXPECT_EQ(std::string(error.what()).find('\n'), std::string::npos);
    EXPECT_THROW(RecordedBlobsLog(path).checkRemaining(), InputError);
    std::filesystem::remove(path);
  }
}

/// Reads the log in a child whose address space is capped 512 MiB above what it uses now, so
/// that following a count of billions would fail with bad_alloc instead of the InputError.
void expectRefusedWithinMemoryCap(const std::string& path, const std::string& message) {
  EXPECT_EXIT(
      {
        rlimit cap{};
        std::ifstream status("/proc/self/status");
        long vm_size_kb = 0;
        for (std::string line; std::getline(status, line);)
          if (line.rfind("VmSize:", 0) == 0) vm_size_kb = std::stol(line.substr(7));
        cap.rlim_cur = cap.rlim_max = static_cast<rlim_t>(vm_size_kb + 512 * 1024) * 1024;
        if (vm_size_kb == 0 || setrlimit(RLIMIT_AS, &cap) != 0) _exit(3);
        try {
          forEachRecordedBlobs(path, [](const blobs_t&) { return true; });
        } catch (const InputError& e) {
          std::fprintf(stderr, "%s\n", e.what());
          _exit(2);
        } catch (const std::exception& e) {
          std::fprintf(stderr, "not an InputError: %s\n", e.what());
          _exit(1);
        }
        _exit(0);
      },
      testing::ExitedWithCode(2), message);
}

TEST(RecordedBlobsLog, CountsClaimingBillionsAreRefusedWithoutAllocating) {
  std::vector<std::uint8_t> cameras = encode(sampleBlobs(0));
  putInt32(cameras, kCameraCountOffset, 2'147'483'647);
  std::vector<std::uint8_t> blobs = encode(sampleBlobs(0));
  putInt32(blobs, kFirstBlobCountOffset + 12 + 3 * kBlobBytes, 2'000'000'000);
  const std::string path = tempPath("billions");
  writeLog(path, {{kBlobsChannel, encode(sampleBlobs(0))}, {kStatusChannel, {1, 2, 3}}, {kBlobsChannel, cameras}});
  expectRefusedWithinMemoryCap(
      path, "^" + path + ": event 2: camera_count = 2147483647: needs at least 25769803800 bytes, the event holds " +
                std::to_string(cameras.size()) + "\n$");
  writeLog(path, {{kBlobsChannel, blobs}});
  expectRefusedWithinMemoryCap(path, "event 0: cameras\\[1\\].blob_count = 2000000000: needs at least");
  std::filesystem::remove(path);
}

TEST(RecordedBlobsLog, AMissingFileIsOneLine) {
  try {
    RecordedBlobsLog log("/nonexistent/blobs.lcmlog");
    FAIL() << "opened";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/blobs.lcmlog: cannot be read as an LCM log");
  }
}

}  // namespace
}  // namespace fingertrack
