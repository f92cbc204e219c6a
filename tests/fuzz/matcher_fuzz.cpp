// The chain matcher on arbitrary 3-D point sets (and an optional prior): identified markers are
// distinct candidates of the set, and their positions are those candidates'.
#include <cstdlib>
#include <cstring>
#include <optional>
#include <vector>

#include "fingertrack/matching/chain_matcher.hpp"

namespace {

// Points inside a 0.5 m cube, a few millimetres per step: chains of the glove's link lengths
// occur often enough for the matcher's deeper paths to be reached.
double coordinate(std::uint16_t raw) { return raw * (0.5 / 65535.0); }

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  static const fingertrack::GloveModel glove{};
  static const fingertrack::MatcherOptions options{};
  static fingertrack::MatcherScratch scratch;
  static std::vector<fingertrack::StereoCandidate> candidates;
  const bool with_prior = (data[0] & 1) != 0;
  ++data;
  --size;
  std::optional<fingertrack::MarkerPrior> prior;
  auto take = [&](fingertrack::Vec3& point) {
    if (size < 6) return false;
    std::uint16_t raw[3];
    std::memcpy(raw, data, sizeof raw);
    point = {coordinate(raw[0]), coordinate(raw[1]), coordinate(raw[2])};
    data += 6;
    size -= 6;
    return true;
  };
  if (with_prior) {
    prior.emplace();
    for (std::size_t m = 0; m < fingertrack::kMarkerCount; ++m) prior->valid[m] = take(prior->positions[m]);
  }
  candidates.clear();
  fingertrack::Vec3 point;
  while (candidates.size() < 400 && take(point)) {
    fingertrack::StereoCandidate candidate;
    candidate.p_world = point;
    candidate.blob_a = static_cast<int>(candidates.size());
    candidate.blob_b = static_cast<int>(candidates.size());
    candidates.push_back(candidate);
  }
  const fingertrack::ChainMatch match = fingertrack::matchChain(glove, candidates, options, prior, scratch);
  for (std::size_t m = 0; m < fingertrack::kMarkerCount; ++m) {
    const int index = match.candidate[m];
    if (index < -1 || index >= static_cast<int>(candidates.size())) std::abort();
    if (index < 0) continue;
    if (match.positions[m] != candidates[static_cast<std::size_t>(index)].p_world) std::abort();
    for (std::size_t other = m + 1; other < fingertrack::kMarkerCount; ++other)
      if (match.candidate[other] == index) std::abort();
  }
  return 0;
}
