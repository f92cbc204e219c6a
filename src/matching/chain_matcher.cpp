#include "fingertrack/matching/chain_matcher.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Eigenvalues>

namespace fingertrack {

namespace {

constexpr int kLinkCount = kMarkerCount - 1;
constexpr double kInfiniteCost = std::numeric_limits<double>::infinity();

// Spatial hash: cells as large as the longest link, so every neighbour of a candidate lies in
// the 3×3×3 block of cells around it. 21 bits per axis cover ±10⁶ cells.
constexpr int kCellBits = 21;
constexpr std::int64_t kCellOffset = std::int64_t{1} << (kCellBits - 1);

std::int64_t cellCoordinate(double coordinate, double cell_size) {
  const double cell = std::floor(coordinate / cell_size);
  const double limit = static_cast<double>(kCellOffset - 2);
  return static_cast<std::int64_t>(std::clamp(cell, -limit, limit));
}

std::int64_t cellKey(std::int64_t ix, std::int64_t iy, std::int64_t iz) {
  return ((ix + kCellOffset) << (2 * kCellBits)) | ((iy + kCellOffset) << kCellBits) |
         (iz + kCellOffset);
}

bool sameBlob(CameraIndex camera_x, int blob_x, CameraIndex camera_y, int blob_y) {
  return blob_x >= 0 && camera_x == camera_y && blob_x == blob_y;
}

/// Two candidates sharing a blob of any camera cannot both be markers.
bool shareBlob(const StereoCandidate& x, const StereoCandidate& y) {
  return sameBlob(x.camera_a, x.blob_a, y.camera_a, y.blob_a) ||
         sameBlob(x.camera_a, x.blob_a, y.camera_b, y.blob_b) ||
         sameBlob(x.camera_b, x.blob_b, y.camera_a, y.blob_a) ||
         sameBlob(x.camera_b, x.blob_b, y.camera_b, y.blob_b);
}

/// Pairs of candidates at distance ≈ each link length, as one CSR adjacency per link.
void buildNeighbourGraph(const GloveModel& glove, std::span<const StereoCandidate> candidates,
                         const MatcherOptions& options, MatcherScratch& scratch) {
  const int count = static_cast<int>(candidates.size());
  const double tolerance = options.length_tolerance;
  const double cell_size =
      *std::max_element(glove.link_lengths.begin(), glove.link_lengths.end()) + tolerance;

  scratch.cells.clear();
  for (int i = 0; i < count; ++i) {
    if (!scratch.usable[static_cast<size_t>(i)]) continue;
    const Vec3& p = candidates[static_cast<size_t>(i)].p_world;
    scratch.cells.emplace_back(cellKey(cellCoordinate(p.x(), cell_size),
                                       cellCoordinate(p.y(), cell_size),
                                       cellCoordinate(p.z(), cell_size)),
                               i);
  }
  std::sort(scratch.cells.begin(), scratch.cells.end());

  scratch.edges.clear();
  const auto key_less = [](const std::pair<std::int64_t, int>& cell, std::int64_t key) {
    return cell.first < key;
  };
  for (int i = 0; i < count; ++i) {
    if (!scratch.usable[static_cast<size_t>(i)]) continue;
    const Vec3& p = candidates[static_cast<size_t>(i)].p_world;
    const std::int64_t ix = cellCoordinate(p.x(), cell_size);
    const std::int64_t iy = cellCoordinate(p.y(), cell_size);
    const std::int64_t iz = cellCoordinate(p.z(), cell_size);
    for (std::int64_t dx = -1; dx <= 1; ++dx) {
      for (std::int64_t dy = -1; dy <= 1; ++dy) {
        // z is the least significant part of the key: the three z cells are one key range.
        const std::int64_t first_key = cellKey(ix + dx, iy + dy, iz - 1);
        const std::int64_t last_key = cellKey(ix + dx, iy + dy, iz + 1);
        for (auto it = std::lower_bound(scratch.cells.begin(), scratch.cells.end(), first_key,
                                        key_less);
             it != scratch.cells.end() && it->first <= last_key; ++it) {
          const int j = it->second;
          if (j <= i) continue;
          const double distance = (candidates[static_cast<size_t>(j)].p_world - p).norm();
          for (int link = 0; link < kLinkCount; ++link) {
            if (std::abs(distance - glove.link_lengths[static_cast<size_t>(link)]) <= tolerance) {
              scratch.edges.push_back({i, j, link});
            }
          }
        }
      }
    }
  }

  for (int link = 0; link < kLinkCount; ++link) {
    std::vector<int>& offsets = scratch.link_offsets[static_cast<size_t>(link)];
    std::vector<int>& targets = scratch.link_targets[static_cast<size_t>(link)];
    offsets.assign(static_cast<size_t>(count) + 1, 0);
    for (const MatcherScratch::Edge& edge : scratch.edges) {
      if (edge.link != link) continue;
      ++offsets[static_cast<size_t>(edge.from)];
      ++offsets[static_cast<size_t>(edge.to)];
    }
    // Inclusive prefix sums mark the end of each range; filling backwards leaves its start.
    for (int i = 1; i <= count; ++i) {
      offsets[static_cast<size_t>(i)] += offsets[static_cast<size_t>(i - 1)];
    }
    targets.resize(static_cast<size_t>(offsets[static_cast<size_t>(count)]));
    for (const MatcherScratch::Edge& edge : scratch.edges) {
      if (edge.link != link) continue;
      targets[static_cast<size_t>(--offsets[static_cast<size_t>(edge.from)])] = edge.to;
      targets[static_cast<size_t>(--offsets[static_cast<size_t>(edge.to)])] = edge.from;
    }
  }
}

std::span<const int> linkNeighbours(const MatcherScratch& scratch, int link, int candidate) {
  const std::vector<int>& offsets = scratch.link_offsets[static_cast<size_t>(link)];
  const std::vector<int>& targets = scratch.link_targets[static_cast<size_t>(link)];
  const size_t begin = static_cast<size_t>(offsets[static_cast<size_t>(candidate)]);
  const size_t end = static_cast<size_t>(offsets[static_cast<size_t>(candidate) + 1]);
  return std::span<const int>(targets).subspan(begin, end - begin);
}

/// The reading of a 3-point chain (start marker, direction) its two distances fit.
bool fitsLinks(const GloveModel& glove, double tolerance, int first_link, double d1, double d2) {
  return std::abs(d1 - glove.link_lengths[static_cast<size_t>(first_link)]) <= tolerance &&
         std::abs(d2 - glove.link_lengths[static_cast<size_t>(first_link) + 1]) <= tolerance;
}

enum class SearchMode {
  /// All four markers; gated by the prior where it is valid.
  kFull,
  /// Two or three markers, each inside the gate of its valid predicted marker.
  kPriorPartial,
  /// Exactly the markers of `required` (three consecutive), identified by link lengths alone.
  kUnambiguousTriple,
};

struct Chain {
  std::array<int, kMarkerCount> candidate{-1, -1, -1, -1};
  int found = 0;
  double cost = kInfiniteCost;
};

/// Depth-first search over the markers p0..p3 with branch and bound on the cost (every term is
/// non-negative, so a partial cost above the best complete one cannot win).
class ChainSearch {
 public:
  ChainSearch(const GloveModel& glove, std::span<const StereoCandidate> candidates,
              const MatcherOptions& options, const MarkerPrior* prior,
              const MatcherScratch& scratch)
      : glove_(glove), candidates_(candidates), options_(options), prior_(prior),
        scratch_(scratch) {}

  Chain run(SearchMode mode, std::array<bool, kMarkerCount> required = {true, true, true, true}) {
    mode_ = mode;
    required_ = required;
    best_ = Chain{};
    best_.found = 0;
    Chain current;
    current.cost = 0.0;
    extend(0, current);
    return best_;
  }

 private:
  bool gated(int marker) const { return prior_ != nullptr && prior_->valid[static_cast<size_t>(marker)]; }

  bool mayBeBetter(const Chain& current, int next_marker) const {
    const int reachable = current.found + (kMarkerCount - next_marker);
    if (reachable != best_.found) return reachable > best_.found;
    return current.cost < best_.cost;
  }

  bool skipAllowed(int marker) const {
    switch (mode_) {
      case SearchMode::kFull: return false;
      case SearchMode::kPriorPartial: return true;
      case SearchMode::kUnambiguousTriple: return !required_[static_cast<size_t>(marker)];
    }
    return false;
  }

  /// Cost of `candidate` as `marker` given the markers chosen before it, or +∞ if it breaks a
  /// hard limit.
  double placementCost(const Chain& current, int marker, int candidate) const {
    const StereoCandidate& placed = candidates_[static_cast<size_t>(candidate)];
    double cost = square(placed.reprojection_rms_px / options_.reprojection_scale_px);
    if (gated(marker)) {
      const double distance =
          (placed.p_world - prior_->positions[static_cast<size_t>(marker)]).norm();
      if (distance > options_.prior_gate) return kInfiniteCost;
      cost += square(distance / options_.prior_gate);
    }
    for (int earlier = 0; earlier < marker; ++earlier) {
      const int other = current.candidate[static_cast<size_t>(earlier)];
      if (other < 0) continue;
      const StereoCandidate& chosen = candidates_[static_cast<size_t>(other)];
      if (other == candidate || shareBlob(chosen, placed)) return kInfiniteCost;
      const double distance = (chosen.p_world - placed.p_world).norm();
      if (earlier == marker - 1) {
        const double residual = distance - glove_.link_lengths[static_cast<size_t>(earlier)];
        if (std::abs(residual) > options_.length_tolerance) return kInfiniteCost;
        cost += square(residual / options_.length_tolerance);
      } else if (!withinReach(earlier, marker, distance)) {
        return kInfiniteCost;
      }
    }
    return cost;
  }

  /// Markers with missing ones between them: only the triangle inequalities of the links.
  bool withinReach(int earlier, int later, double distance) const {
    double longest = 0.0;
    for (int link = earlier; link < later; ++link) {
      longest += glove_.link_lengths[static_cast<size_t>(link)];
    }
    if (distance > longest + options_.length_tolerance) return false;
    if (later - earlier == 2) {
      const double shortest = std::abs(glove_.link_lengths[static_cast<size_t>(earlier)] -
                                       glove_.link_lengths[static_cast<size_t>(earlier) + 1]);
      if (distance < shortest - options_.length_tolerance) return false;
    }
    return true;
  }

  void place(int marker, int candidate, Chain& current) {
    const double cost = placementCost(current, marker, candidate);
    if (cost == kInfiniteCost) return;
    const double saved_cost = current.cost;
    current.candidate[static_cast<size_t>(marker)] = candidate;
    current.cost += cost;
    ++current.found;
    if (mayBeBetter(current, marker + 1)) extend(marker + 1, current);
    --current.found;
    current.cost = saved_cost;
    current.candidate[static_cast<size_t>(marker)] = -1;
  }

  void extend(int marker, Chain& current) {
    if (marker == kMarkerCount) {
      finish(current);
      return;
    }
    const bool must_skip = mode_ == SearchMode::kUnambiguousTriple
                               ? !required_[static_cast<size_t>(marker)]
                               : mode_ == SearchMode::kPriorPartial && !gated(marker);
    if (!must_skip) {
      const int previous = marker > 0 ? current.candidate[static_cast<size_t>(marker) - 1] : -1;
      if (gated(marker)) {
        for (const int candidate : scratch_.gated[static_cast<size_t>(marker)]) {
          place(marker, candidate, current);
        }
      } else if (previous >= 0) {
        for (const int candidate : linkNeighbours(scratch_, marker - 1, previous)) {
          place(marker, candidate, current);
        }
      } else if (current.found == 0 && marker < kLinkCount) {
        // The first marker of an ungated chain: any candidate with a neighbour at the next link.
        for (int candidate = 0; candidate < static_cast<int>(candidates_.size()); ++candidate) {
          if (!linkNeighbours(scratch_, marker, candidate).empty()) {
            place(marker, candidate, current);
          }
        }
      }
    }
    if (skipAllowed(marker) && mayBeBetter(current, marker + 1)) extend(marker + 1, current);
  }

  void finish(const Chain& current) {
    double cost = current.cost;
    switch (mode_) {
      case SearchMode::kFull: {
        const double shape_cost = fullChainShapeCost(current);
        if (shape_cost == kInfiniteCost) return;
        cost += shape_cost;
        break;
      }
      case SearchMode::kPriorPartial:
        if (current.found < options_.min_partial_markers || current.found == kMarkerCount) return;
        break;
      case SearchMode::kUnambiguousTriple:
        if (!unambiguousTriple(current)) return;
        break;
    }
    if (current.found > best_.found || (current.found == best_.found && cost < best_.cost)) {
      best_ = current;
      best_.cost = cost;
    }
  }

  const Vec3& position(const Chain& chain, int marker) const {
    return candidates_[static_cast<size_t>(chain.candidate[static_cast<size_t>(marker)])].p_world;
  }

  /// Planarity cost of four markers, or +∞ when the chain is not planar, not convex or bends
  /// further than a finger can.
  double fullChainShapeCost(const Chain& chain) const {
    std::array<Vec3, kLinkCount> directions;
    for (int link = 0; link < kLinkCount; ++link) {
      directions[static_cast<size_t>(link)] =
          (position(chain, link + 1) - position(chain, link)).normalized();
    }
    const Vec3 turn_first = directions[0].cross(directions[1]);
    const Vec3 turn_second = directions[1].cross(directions[2]);
    const double larger_turn = std::max(turn_first.norm(), turn_second.norm());
    const double opposite_turn = larger_turn > 0.0 ? -turn_first.dot(turn_second) / larger_turn : 0.0;
    if (opposite_turn > std::sin(options_.convexity_tolerance)) return kInfiniteCost;
    const double min_cos_bend = std::cos(options_.max_bend);
    if (directions[0].dot(directions[1]) < min_cos_bend ||
        directions[1].dot(directions[2]) < min_cos_bend) {
      return kInfiniteCost;
    }

    Vec3 centroid = Vec3::Zero();
    for (int marker = 0; marker < kMarkerCount; ++marker) centroid += position(chain, marker);
    centroid /= kMarkerCount;
    Mat3 scatter = Mat3::Zero();
    for (int marker = 0; marker < kMarkerCount; ++marker) {
      const Vec3 offset = position(chain, marker) - centroid;
      scatter.noalias() += offset * offset.transpose();
    }
    const Eigen::SelfAdjointEigenSolver<Mat3> solver(scatter);
    const Vec3 normal = solver.eigenvectors().col(0);
    double planarity = 0.0;
    for (int marker = 0; marker < kMarkerCount; ++marker) {
      planarity = std::max(planarity, std::abs(normal.dot(position(chain, marker) - centroid)));
    }
    if (!(planarity <= options_.planarity_tolerance)) return kInfiniteCost;
    return square(planarity / options_.planarity_tolerance);
  }

  /// Three consecutive markers whose two distances fit no other reading (other start marker,
  /// or the reverse direction).
  bool unambiguousTriple(const Chain& chain) const {
    if (chain.found != 3) return false;
    const int first = chain.candidate[0] >= 0 ? 0 : 1;
    const double d1 = (position(chain, first + 1) - position(chain, first)).norm();
    const double d2 = (position(chain, first + 2) - position(chain, first + 1)).norm();
    const double tolerance = options_.length_tolerance;
    int readings = 0;
    for (int first_link = 0; first_link + 1 < kLinkCount; ++first_link) {
      readings += fitsLinks(glove_, tolerance, first_link, d1, d2) ? 1 : 0;
      readings += fitsLinks(glove_, tolerance, first_link, d2, d1) ? 1 : 0;
    }
    return readings == 1;
  }

  static double square(double x) { return x * x; }

  const GloveModel& glove_;
  std::span<const StereoCandidate> candidates_;
  const MatcherOptions& options_;
  const MarkerPrior* prior_;
  const MatcherScratch& scratch_;
  SearchMode mode_ = SearchMode::kFull;
  std::array<bool, kMarkerCount> required_{true, true, true, true};
  Chain best_;
};

void gateByPrior(std::span<const StereoCandidate> candidates, const MarkerPrior& prior,
                 const MatcherOptions& options, MatcherScratch& scratch) {
  for (int marker = 0; marker < kMarkerCount; ++marker) {
    std::vector<int>& gated = scratch.gated[static_cast<size_t>(marker)];
    gated.clear();
    if (!prior.valid[static_cast<size_t>(marker)]) continue;
    const Vec3& predicted = prior.positions[static_cast<size_t>(marker)];
    for (int i = 0; i < static_cast<int>(candidates.size()); ++i) {
      if (!scratch.usable[static_cast<size_t>(i)]) continue;
      if ((candidates[static_cast<size_t>(i)].p_world - predicted).norm() <= options.prior_gate) {
        gated.push_back(i);
      }
    }
    // Nearest first, so that the bound prunes the search early.
    std::sort(gated.begin(), gated.end(), [&](int x, int y) {
      return (candidates[static_cast<size_t>(x)].p_world - predicted).squaredNorm() <
             (candidates[static_cast<size_t>(y)].p_world - predicted).squaredNorm();
    });
  }
}

bool usablePrior(const std::optional<MarkerPrior>& prior) {
  if (!prior) return false;
  for (int marker = 0; marker < kMarkerCount; ++marker) {
    if (prior->valid[static_cast<size_t>(marker)] &&
        prior->positions[static_cast<size_t>(marker)].allFinite()) {
      return true;
    }
  }
  return false;
}

}  // namespace

Violations MatcherOptions::validate() const {
  Checks checks;
  checks.positive("length_tolerance", length_tolerance)
      .positive("planarity_tolerance", planarity_tolerance)
      .inRange("convexity_tolerance", convexity_tolerance, 0.0, kPi / 2)
      .inRange("max_bend", max_bend, 0.0, kPi)
      .positive("prior_gate", prior_gate)
      .positive("reprojection_scale_px", reprojection_scale_px)
      .inRange("min_partial_markers", min_partial_markers, 2, 3);
  return checks.take();
}

int ChainMatch::foundCount() const {
  return static_cast<int>(std::count_if(candidate.begin(), candidate.end(),
                                        [](int index) { return index >= 0; }));
}

ChainMatch matchChain(const GloveModel& glove, std::span<const StereoCandidate> candidates,
                      const MatcherOptions& options, const std::optional<MarkerPrior>& prior,
                      MatcherScratch& scratch) {
  scratch.usable.resize(candidates.size());
  for (size_t i = 0; i < candidates.size(); ++i) {
    scratch.usable[i] = candidates[i].p_world.allFinite() &&
                        std::isfinite(candidates[i].reprojection_rms_px);
  }
  buildNeighbourGraph(glove, candidates, options, scratch);

  const bool has_prior = usablePrior(prior);
  MarkerPrior gating_prior;
  if (has_prior) {
    gating_prior = *prior;
    for (int marker = 0; marker < kMarkerCount; ++marker) {
      bool& valid = gating_prior.valid[static_cast<size_t>(marker)];
      valid = valid && gating_prior.positions[static_cast<size_t>(marker)].allFinite();
    }
    gateByPrior(candidates, gating_prior, options, scratch);
  } else {
    for (std::vector<int>& gated : scratch.gated) gated.clear();
  }

  ChainSearch search(glove, candidates, options, has_prior ? &gating_prior : nullptr, scratch);
  Chain best = search.run(SearchMode::kFull);
  if (best.found < kMarkerCount) {
    if (has_prior) {
      best = search.run(SearchMode::kPriorPartial);
    } else {
      const Chain base_side = search.run(SearchMode::kUnambiguousTriple, {true, true, true, false});
      const Chain tip_side = search.run(SearchMode::kUnambiguousTriple, {false, true, true, true});
      best = tip_side.found > base_side.found ||
                     (tip_side.found == base_side.found && tip_side.cost < base_side.cost)
                 ? tip_side
                 : base_side;
    }
  }

  ChainMatch match;
  if (best.found == 0) return match;
  match.candidate = best.candidate;
  match.cost = best.cost;
  for (int marker = 0; marker < kMarkerCount; ++marker) {
    const int index = best.candidate[static_cast<size_t>(marker)];
    if (index >= 0) {
      match.positions[static_cast<size_t>(marker)] = candidates[static_cast<size_t>(index)].p_world;
    }
  }
  return match;
}

}  // namespace fingertrack
