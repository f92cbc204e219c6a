#include "fingertrack/aravis/frame_decoding.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <vector>

#include "fingertrack/aravis/aravis_source.hpp"
#include "fingertrack/aravis/gvcp_probe.hpp"

namespace fingertrack {
namespace {

std::vector<BlockIdTracker::Step> feed(const std::vector<std::uint64_t>& ids) {
  BlockIdTracker tracker;
  std::vector<BlockIdTracker::Step> steps;
  for (std::uint64_t id : ids) steps.push_back(tracker.next(id));
  return steps;
}

TEST(BlockIdTracker, ConsecutiveIdsDropNothing) {
  const auto steps = feed({7, 8, 9});
  EXPECT_EQ(steps[0].sequence, 7);
  EXPECT_EQ(steps[2].sequence, 9);
  for (const auto& s : steps) EXPECT_EQ(s.dropped_before, 0);
}

TEST(BlockIdTracker, GapsCountAsDropped) {
  const auto steps = feed({100, 101, 104, 105});
  EXPECT_EQ(steps[2].sequence, 104);
  EXPECT_EQ(steps[2].dropped_before, 2);
  EXPECT_EQ(steps[3].dropped_before, 0);
}

TEST(StreamLossCounter, IncompleteBuffersBetweenCompleteOnesAreNotChargedAsNeverArrived) {
  StreamLossCounter losses;
  EXPECT_EQ(losses.complete(10).never_arrived, 0);
  losses.incomplete();  // 11, damaged
  const auto after_damage = losses.complete(12);
  EXPECT_EQ(after_damage.sequence, 12);
  EXPECT_EQ(after_damage.lost_before, 1);
  EXPECT_EQ(after_damage.never_arrived, 0);
  losses.incomplete();  // 13 damaged, 14 and 15 never came
  const auto after_both = losses.complete(16);
  EXPECT_EQ(after_both.lost_before, 3);
  EXPECT_EQ(after_both.never_arrived, 2);
  EXPECT_EQ(losses.complete(17).lost_before, 0);
}

TEST(StreamLossCounter, IncompleteBuffersWithStrayIdsAtTheStartChargeNothing) {
  // What a loaded run saw: two buffers Aravis never filled (id 0) before the fake camera's first
  // frame, 65,401. Counting starts at the first complete frame.
  StreamLossCounter losses;
  losses.incomplete();
  losses.incomplete();
  const auto first = losses.complete(65402);
  EXPECT_EQ(first.never_arrived, 0);
  EXPECT_EQ(first.sequence, 65402);
  EXPECT_EQ(first.lost_before, 2);
  const auto second = losses.complete(65403);
  EXPECT_EQ(second.never_arrived, 0);
  EXPECT_EQ(second.lost_before, 0);
}

TEST(BlockIdTracker, GigEVisionWrapSkipsTheReservedZero) {
  const auto steps = feed({65534, 65535, 1, 2});
  EXPECT_EQ(steps[2].sequence, 65536);
  EXPECT_EQ(steps[2].dropped_before, 0);
  EXPECT_EQ(steps[3].sequence, 65537);
}

TEST(BlockIdTracker, WrapWithLossCountsTheLostFramesOnly) {
  // 65535 and 1 were lost; 0 is no frame.
  const auto steps = feed({65534, 2});
  EXPECT_EQ(steps[1].dropped_before, 2);
  EXPECT_EQ(steps[1].sequence, 65534 + 3);
}

TEST(BlockIdTracker, ACameraThatSendsZeroIsNotChargedForIt) {
  const auto steps = feed({65535, 0, 1, 65535, 1});
  EXPECT_EQ(steps[1].dropped_before, 0);
  EXPECT_EQ(steps[1].sequence, 65536);
  EXPECT_EQ(steps[2].sequence, 65537);
  // This camera uses 0, so 65535 → 1 did lose frame 0.
  EXPECT_EQ(steps[4].dropped_before, 1);
}

TEST(BlockIdTracker, SixtyFourBitIdsDoNotWrapAt16Bits) {
  const auto steps = feed({70000, 70001, 70003});
  EXPECT_EQ(steps[1].dropped_before, 0);
  EXPECT_EQ(steps[2].dropped_before, 1);
  EXPECT_EQ(steps[2].sequence, 70003);
}

TEST(BlockIdTracker, ARestartedCounterResynchronisesWithoutAHugeGap) {
  const auto steps = feed({500, 501, 3, 4});
  EXPECT_EQ(steps[2].dropped_before, 0);
  EXPECT_EQ(steps[2].sequence, 502);
  EXPECT_EQ(steps[3].sequence, 503);
}

TEST(BlockIdTracker, ALateBufferTakesItsOwnPlaceAndShiftsNothing) {
  // 102 waited for resends and came after 103 and 104.
  const auto steps = feed({101, 103, 104, 102, 105});
  EXPECT_EQ(steps[1].dropped_before, 1);
  EXPECT_EQ(steps[3].sequence, 102);
  EXPECT_EQ(steps[3].dropped_before, 0);
  EXPECT_EQ(steps[4].sequence, 105);
  EXPECT_EQ(steps[4].dropped_before, 0);
}

TEST(CopyMonoToGrey8, Mono8RowsWithPaddingArePacked) {
  const std::vector<std::uint8_t> data = {1, 2, 3, 99, 4, 5, 6, 99};
  Image out;
  ASSERT_TRUE(copyMonoToGrey8(data.data(), data.size(), 3, 2, 4, 8, out));
  EXPECT_EQ(out.width_px, 3);
  EXPECT_EQ(out.height_px, 2);
  EXPECT_EQ(out.pixels, (std::vector<std::uint8_t>{1, 2, 3, 4, 5, 6}));
}

TEST(CopyMonoToGrey8, WideFormatsKeepTheirTopEightBits) {
  // Little endian: 0x1234, 0xFFFF, 0x0000, 0x0100.
  const std::vector<std::uint8_t> mono16 = {0x34, 0x12, 0xFF, 0xFF, 0x00, 0x00, 0x00, 0x01};
  Image out;
  ASSERT_TRUE(copyMonoToGrey8(mono16.data(), mono16.size(), 2, 2, 4, 16, out));
  EXPECT_EQ(out.pixels, (std::vector<std::uint8_t>{0x12, 0xFF, 0x00, 0x01}));

  // Mono12: 0xABC → 0xAB, full scale 0xFFF → 255, and a stray high bit saturates.
  const std::vector<std::uint8_t> mono12 = {0xBC, 0x0A, 0xFF, 0x0F, 0x10, 0x00, 0xFF, 0xFF};
  ASSERT_TRUE(copyMonoToGrey8(mono12.data(), mono12.size(), 4, 1, 8, 12, out));
  EXPECT_EQ(out.pixels, (std::vector<std::uint8_t>{0xAB, 0xFF, 0x01, 0xFF}));
}

TEST(CopyMonoToGrey8, ShortBufferIsRejectedAndLeavesTheImage) {
  const std::vector<std::uint8_t> data(11, 7);
  Image out(2, 2, 5);
  EXPECT_FALSE(copyMonoToGrey8(data.data(), data.size(), 3, 4, 3, 8, out));
  EXPECT_FALSE(copyMonoToGrey8(data.data(), data.size(), 3, 2, 2, 8, out));  // stride < row
  EXPECT_FALSE(copyMonoToGrey8(data.data(), data.size(), 2, 2, 4, 24, out));
  EXPECT_EQ(out.width_px, 2);
  EXPECT_EQ(out.pixels, (std::vector<std::uint8_t>(4, 5)));
}

TEST(CopyMonoToGrey8, SecondFrameReusesTheMemory) {
  const std::vector<std::uint8_t> data(64 * 48, 3);
  Image out;
  ASSERT_TRUE(copyMonoToGrey8(data.data(), data.size(), 64, 48, 64, 8, out));
  const std::uint8_t* memory = out.pixels.data();
  ASSERT_TRUE(copyMonoToGrey8(data.data(), data.size(), 64, 48, 64, 8, out));
  EXPECT_EQ(out.pixels.data(), memory);
}

TEST(AravisTrigger, ParsesTheThreeModes) {
  EXPECT_EQ(parseAravisTrigger("free_run"), (AravisTrigger{AravisTrigger::Mode::kFreeRun, 0}));
  EXPECT_EQ(parseAravisTrigger("software"), (AravisTrigger{AravisTrigger::Mode::kSoftware, 0}));
  EXPECT_EQ(parseAravisTrigger("line:2"), (AravisTrigger{AravisTrigger::Mode::kLine, 2}));
  EXPECT_EQ(toString(*parseAravisTrigger("line:12")), "line:12");
  for (const char* bad : {"", "line:", "line:x", "line:-1", "line:123", "Software", "hw"})
    EXPECT_FALSE(parseAravisTrigger(bad).has_value()) << bad;
}

TEST(AravisOptions, DefaultsAreValidAndEveryBadValueIsNamed) {
  EXPECT_TRUE(AravisOptions{}.validate().empty());
  AravisOptions bad;
  bad.width_px = 0;
  bad.pixel_format = "RGB8";
  bad.exposure_us = -1.0;
  bad.frame_rate_hz = 30.0;
  bad.trigger = AravisTrigger{AravisTrigger::Mode::kSoftware, 0};
  bad.buffer_count = 1;
  bad.packet_size_bytes = 100;
  bad.probe_after_ms = 5.0;
  bad.probe_timeout_ms = 0.0;
  bad.probe_attempts = 0;
  std::vector<std::string> keys;
  for (const Violation& v : bad.validate()) keys.push_back(v.key);
  EXPECT_EQ(keys, (std::vector<std::string>{"width_px", "pixel_format", "exposure_us",
                                            "frame_rate_hz", "buffer_count",
                                            "packet_size_bytes", "probe_after_ms",
                                            "probe_timeout_ms", "probe_attempts"}));
  AravisOptions off;
  off.probe_after_ms = 0.0;
  EXPECT_TRUE(off.validate().empty()) << "0 turns the probe off";
}

// The bytes of GigE Vision 2.0's READREG_CMD (section 15.4) and its acknowledgement.
TEST(GvcpProbe, ReadRegisterCommandIsTheSpecsLayout) {
  const auto packet = encodeGvcpReadRegister(0x1234, kGvcpControlPrivilegeRegister);
  EXPECT_EQ(packet, (std::array<std::uint8_t, 12>{0x42, 0x01, 0x00, 0x80, 0x00, 0x04, 0x12, 0x34,
                                                  0x00, 0x00, 0x0a, 0x00}));
}

TEST(GvcpProbe, AcknowledgementsAreMatchedToTheirRequest) {
  const std::uint8_t ok[] = {0x00, 0x00, 0x00, 0x81, 0x00, 0x04, 0x12, 0x34, 0x00, 0x00, 0x00, 0x02};
  GvcpReadAck ack = decodeGvcpReadRegisterAck(ok, sizeof ok, 0x1234);
  EXPECT_TRUE(ack.answered);
  ASSERT_TRUE(ack.value.has_value());
  EXPECT_EQ(*ack.value, 2u);
  EXPECT_FALSE(decodeGvcpReadRegisterAck(ok, sizeof ok, 0x1235).answered) << "another request's answer";
  EXPECT_FALSE(decodeGvcpReadRegisterAck(ok, 7, 0x1234).answered) << "shorter than a header";
  // An error status (here GEV_STATUS_ACCESS_DENIED) is an answer without a value: the camera is there.
  const std::uint8_t denied[] = {0x80, 0x06, 0x00, 0x81, 0x00, 0x00, 0x12, 0x34};
  ack = decodeGvcpReadRegisterAck(denied, sizeof denied, 0x1234);
  EXPECT_TRUE(ack.answered);
  EXPECT_FALSE(ack.value.has_value());
  const std::uint8_t write_ack[] = {0x00, 0x00, 0x00, 0x83, 0x00, 0x04, 0x12, 0x34, 0x00, 0x00, 0x00, 0x01};
  EXPECT_FALSE(decodeGvcpReadRegisterAck(write_ack, sizeof write_ack, 0x1234).answered);
}

}  // namespace
}  // namespace fingertrack
