// Publishes the sample poses of publish_test_support.hpp through LcmPublisher and writes their
// encoded bytes to a file, for subscribers written in other languages to compare against.
//   publish_sample_poses COUNT EXPECTED_FILE [URL]
// EXPECTED_FILE holds, per message, a 4-byte big-endian length and the encoded bytes.
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include "fingertrack/publish/lcm_publisher.hpp"
#include "fingertrack/publish/messages.hpp"
#include "publish_test_support.hpp"

int main(int argc, char** argv) {
  using namespace fingertrack;
  if (argc < 3) {
    std::fprintf(stderr, "usage: publish_sample_poses COUNT EXPECTED_FILE [URL]\n");
    return 2;
  }
  const int count = std::atoi(argv[1]);
  std::ofstream expected(argv[2], std::ios::binary);
  // Synchronous: every message leaves, none is dropped from a queue.
  LcmPublisher publisher({.url = argc > 3 ? argv[3] : kDefaultLcmUrl, .threaded = false});
  for (int i = 0; i < count; ++i) {
    const TrackStep step = test::sampleStep(i);
    pose_t pose;
    toPose(step, {step.filter.t, 1'700'000'000'000'000'000, i}, test::sampleGlove(), pose);
    if (!publisher.publish(kPoseChannel, pose)) return 1;
    const std::vector<std::uint8_t> bytes = test::encoded(pose);
    const auto n = static_cast<std::uint32_t>(bytes.size());
    const char length[4] = {static_cast<char>(n >> 24), static_cast<char>(n >> 16),
                            static_cast<char>(n >> 8), static_cast<char>(n)};
    expected.write(length, 4);
    expected.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(n));
  }
  publisher.flush();
  return publisher.stats().published == count && expected.good() ? 0 : 1;
}
