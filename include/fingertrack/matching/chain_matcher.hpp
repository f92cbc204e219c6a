#pragma once
// The sphere-chain matcher (paper, section 5.3): among triangulated candidate points, find the
// path p0 → p1 → p2 → p3 whose successive distances match the glove's link lengths, that lies
// close to a plane and forms a convex polygon. Base and tip cannot swap because the link lengths
// differ. A prior (the filter's predicted markers, passed as a value) orders and gates the search
// and lets partial chains be identified. docs/matching.md explains the search and the scores.
//
// matchChain() is a pure function of its arguments (the scratch is only reused memory); it runs
// on the tracking path: no exceptions, no allocation once the scratch has grown, no NaN.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <utility>
#include <vector>

#include "fingertrack/model/glove.hpp"
#include "fingertrack/stereo/epipolar.hpp"

namespace fingertrack {

struct MatcherOptions {
  // Hard limits: a chain breaking one is not considered.
  /// |distance − link length| allowed per link, metres.
  double length_tolerance = 0.0025;
  /// Largest distance of a marker from the best-fit plane of the four, metres.
  double planarity_tolerance = 0.003;
  /// A chain whose two turns have opposite signs is not convex, unless the smaller turn is below
  /// this angle (so that a straight finger with noise is accepted), radians.
  double convexity_tolerance = degToRad(8.0);
  /// Largest angle between successive links (a finger joint does not fold further), radians.
  double max_bend = degToRad(120.0);
  /// With a prior: a candidate farther than this from a valid predicted marker is not that marker.
  double prior_gate = 0.015;

  // Scores: the cost of a chain is the sum of its squared residuals divided by these (expected
  // spreads of a true chain), see docs/matching.md.
  double length_sigma = 0.0007;
  double planarity_sigma = 0.0007;
  double prior_sigma = 0.002;
  double reprojection_sigma_px = 0.3;
  /// Score of one identified marker in a partial chain: a marker is added only if it costs less.
  double marker_reward = 16.0;
  /// A marker is left unidentified when another chain scoring within ambiguity_margin of the
  /// best puts it more than ambiguity_distance (metres) elsewhere.
  double ambiguity_margin = 1.0;
  double ambiguity_distance = 0.005;

  /// Fewest markers a partial chain may report with a prior (2..3); without a prior only three
  /// consecutive markers whose link lengths identify them unambiguously are reported.
  int min_partial_markers = 2;

  Violations validate() const;
};

/// Predicted marker positions, world frame, with which ones the predictor trusts.
struct MarkerPrior {
  MarkerSet positions{Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  std::array<bool, kMarkerCount> valid{false, false, false, false};
};

struct ChainMatch {
  /// Index into the candidate list for each marker, −1 where the marker was not identified.
  std::array<int, kMarkerCount> candidate{-1, -1, -1, -1};
  /// World positions of the identified markers (zero where not identified).
  MarkerSet positions{Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  /// Sum of squared normalised residuals of the chain the markers were taken from (lower is
  /// better): link lengths, planarity, reprojection and prior distance (docs/matching.md).
  double cost = 0.0;

  int foundCount() const;
  bool full() const { return foundCount() == kMarkerCount; }
  bool found(int marker) const { return candidate[static_cast<size_t>(marker)] >= 0; }
};

/// Reusable working memory of matchChain(). After a call it holds that call's neighbour graph;
/// nothing in it carries over into the next call.
struct MatcherScratch {
  struct Edge {
    int from = 0;
    int to = 0;
    int link = 0;
  };
  /// (grid cell key, candidate index), sorted by key: the spatial hash of the candidates.
  std::vector<std::pair<std::int64_t, int>> cells;
  std::vector<Edge> edges;
  /// Per link k, CSR adjacency: neighbours of i at distance ≈ link k are
  /// link_targets[k][link_offsets[k][i] .. link_offsets[k][i + 1]).
  std::array<std::vector<int>, 3> link_offsets;
  std::array<std::vector<int>, 3> link_targets;
  /// Per marker, candidates inside the prior gate, nearest first.
  std::array<std::vector<int>, kMarkerCount> gated;
  std::vector<char> usable;
};

/// The best chain among `candidates` (indices in the result refer to this span). Without a
/// prior, or with no valid predicted marker, only full chains and unambiguous triples are
/// reported; with one, partial chains of at least min_partial_markers gated markers too.
/// Markers whose identity a near-equal rival contests are left at −1. `options` and `glove` are
/// expected to have passed validate() at configuration time.
ChainMatch matchChain(const GloveModel& glove, std::span<const StereoCandidate> candidates,
                      const MatcherOptions& options, const std::optional<MarkerPrior>& prior,
                      MatcherScratch& scratch);

/// The candidates matchChain could place, as the stereo search's focus: a link length of
/// `glove` (± options.length_tolerance) from another, or within options.prior_gate of one of
/// `predicted_world`. The spans point into `glove` and `predicted_world`, which must outlive it.
CandidateFocus candidateFocus(const GloveModel& glove, const MatcherOptions& options,
                              std::span<const Vec3> predicted_world = {});

}  // namespace fingertrack
