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

  // A glove without positive finite links has no neighbours (validate() rejects it upstream).
  const bool valid_cells = std::isfinite(cell_size) && cell_size > 0.0;
  scratch.cells.clear();
  for (int i = 0; i < count && valid_cells; ++i) {
    if (!scratch.usable[static_cast<size_t>(i)]) continue;
    const Vec3& p = candidates[static_cast<size_t>(i)].p_world;
    scratch.cells.emplace_back(cellKey(cellCoordinate(p.x(), cell_size),
                                       cellCoordinate(p.y(), cell_size),
                                       cellCoordinate(p.z(), cell_size)),
                               i);
  }
  std::sort(scratch.cells.begin(), scratch.cells.end());

  // Each pair once: its own (x, y) column with the later sorted position, and the half of the
  // neighbouring columns with dx > 0 or dx = 0, dy > 0. z is the least significant part of the
  // key, so the three z cells of a column are one key range; visiting the candidates in key
  // order, each column's range start only moves forward, so the sweep is linear after the sort.
  constexpr std::array<std::array<std::int64_t, 2>, 5> kHalfStencil{
      {{0, 0}, {0, 1}, {1, -1}, {1, 0}, {1, 1}}};
  std::array<size_t, kHalfStencil.size()> range_start{};
  scratch.edges.clear();
  const size_t cell_count = scratch.cells.size();
  for (size_t sorted = 0; sorted < cell_count; ++sorted) {
    const int i = scratch.cells[sorted].second;
    const Vec3& p = candidates[static_cast<size_t>(i)].p_world;
    const std::int64_t ix = cellCoordinate(p.x(), cell_size);
    const std::int64_t iy = cellCoordinate(p.y(), cell_size);
    const std::int64_t iz = cellCoordinate(p.z(), cell_size);
    for (size_t column = 0; column < kHalfStencil.size(); ++column) {
      const auto [dx, dy] = kHalfStencil[column];
      const std::int64_t first_key = cellKey(ix + dx, iy + dy, iz - 1);
      const std::int64_t last_key = cellKey(ix + dx, iy + dy, iz + 1);
      size_t& start = range_start[column];
      while (start < cell_count && scratch.cells[start].first < first_key) ++start;
      for (size_t other = column == 0 ? std::max(start, sorted + 1) : start;
           other < cell_count && scratch.cells[other].first <= last_key; ++other) {
        const int j = scratch.cells[other].second;
        const double distance = (candidates[static_cast<size_t>(j)].p_world - p).norm();
        for (int link = 0; link < kLinkCount; ++link) {
          if (std::abs(distance - glove.link_lengths[static_cast<size_t>(link)]) <= tolerance) {
            scratch.edges.push_back({i, j, link});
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

/// Whether d1, d2 fit the links first_link and first_link + 1 (one reading of three points).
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
  kTriple,
};

constexpr std::array<bool, kMarkerCount> kAllMarkers{true, true, true, true};

struct Chain {
  std::array<int, kMarkerCount> candidate{-1, -1, -1, -1};
  int found = 0;
  double cost = 0.0;
  /// marker_reward · found − cost: what the search maximises.
  double score = -kInfiniteCost;
};

/// Asks for the best chain that puts `marker` farther than `distance` from `position`.
struct Exclusion {
  int marker = -1;
  Vec3 position = Vec3::Zero();
  double distance = 0.0;
};

/// Depth-first search over the markers p0..p3 with branch and bound: every cost term is
/// non-negative, so reward · (markers still possible) − cost bounds the score of any extension.
class ChainSearch {
 public:
  ChainSearch(const GloveModel& glove, std::span<const StereoCandidate> candidates,
              const MatcherOptions& options, const MarkerPrior* prior,
              const MatcherScratch& scratch)
      : glove_(glove), candidates_(candidates), options_(options), prior_(prior),
        scratch_(scratch) {}

  /// The best chain of `mode` scoring above `score_floor`; found == 0 when there is none.
  Chain run(SearchMode mode, const std::array<bool, kMarkerCount>& required = kAllMarkers,
            double score_floor = -kInfiniteCost, const Exclusion* exclusion = nullptr,
            const Chain* different_from = nullptr) {
    mode_ = mode;
    required_ = required;
    exclusion_ = exclusion;
    different_from_ = different_from;
    best_ = Chain{};
    best_.score = score_floor;
    Chain current;
    extend(0, current);
    return best_;
  }

  /// Three consecutive markers that no other path through the same three points fits: another
  /// middle point, the reverse direction or the other three-marker pattern. (For a nearly
  /// straight tip, |p1 − p3| is close to the first link, so p3 → p1 → p2 fits p0 → p1 → p2.)
  bool unambiguousTriple(const Chain& chain) const {
    if (chain.found != 3) return false;
    const int first = chain.candidate[0] >= 0 ? 0 : 1;
    const std::array<Vec3, 3> points{position(chain, first), position(chain, first + 1),
                                     position(chain, first + 2)};
    const double tolerance = options_.length_tolerance;
    int readings = 0;
    for (size_t middle = 0; middle < 3; ++middle) {
      const double d1 = (points[(middle + 1) % 3] - points[middle]).norm();
      const double d2 = (points[(middle + 2) % 3] - points[middle]).norm();
      for (int first_link = 0; first_link + 1 < kLinkCount; ++first_link) {
        readings += fitsLinks(glove_, tolerance, first_link, d1, d2) ? 1 : 0;
        readings += fitsLinks(glove_, tolerance, first_link, d2, d1) ? 1 : 0;
      }
    }
    return readings == 1;
  }

 private:
  bool gated(int marker) const {
    return prior_ != nullptr && prior_->valid[static_cast<size_t>(marker)];
  }

  bool mayBeBetter(const Chain& current, int next_marker) const {
    const int reachable = current.found + (kMarkerCount - next_marker);
    return options_.marker_reward * reachable - current.cost > best_.score;
  }

  bool excluded(int marker) const { return exclusion_ != nullptr && exclusion_->marker == marker; }

  bool mustSkip(int marker) const {
    switch (mode_) {
      case SearchMode::kFull: return false;
      case SearchMode::kPriorPartial: return !gated(marker);
      case SearchMode::kTriple: return !required_[static_cast<size_t>(marker)];
    }
    return false;
  }

  bool maySkip(int marker) const {
    return mode_ != SearchMode::kFull && !excluded(marker) &&
           (mode_ == SearchMode::kPriorPartial || !required_[static_cast<size_t>(marker)]);
  }

  /// Cost of `candidate` as `marker` given the markers chosen before it, or +∞ if it breaks a
  /// hard limit.
  double placementCost(const Chain& current, int marker, int candidate) const {
    const StereoCandidate& placed = candidates_[static_cast<size_t>(candidate)];
    if (excluded(marker) &&
        (placed.p_world - exclusion_->position).norm() <= exclusion_->distance) {
      return kInfiniteCost;
    }
    double cost = square(placed.reprojection_rms_px / options_.reprojection_sigma_px);
    if (gated(marker)) {
      const double distance =
          (placed.p_world - prior_->positions[static_cast<size_t>(marker)]).norm();
      if (distance > options_.prior_gate) return kInfiniteCost;
      cost += square(distance / options_.prior_sigma);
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
        cost += square(residual / options_.length_sigma);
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
    if (!mustSkip(marker)) {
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
    if (maySkip(marker) && mayBeBetter(current, marker + 1)) extend(marker + 1, current);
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
      case SearchMode::kTriple:
        if (current.found != 3) return;
        break;
    }
    if (different_from_ != nullptr && sameIdentities(current, *different_from_)) return;
    const double score = options_.marker_reward * current.found - cost;
    if (score > best_.score) {
      best_ = current;
      best_.cost = cost;
      best_.score = score;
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
    // |u × v| is the sine of a turn. Opposite turns are allowed while the smaller one (its
    // component against the larger) stays below the tolerance: a straight finger's turns are
    // noise with random signs.
    const Vec3 turn_first = directions[0].cross(directions[1]);
    const Vec3 turn_second = directions[1].cross(directions[2]);
    const double larger_turn = std::max(turn_first.norm(), turn_second.norm());
    const double opposite_turn =
        larger_turn > 0.0 ? -turn_first.dot(turn_second) / larger_turn : 0.0;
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
    // The closed-form 3×3 solver instead of the iterative one (6 % of matching with a prior,
    // measured): the normal only has to be good to far below planarity_tolerance (for a
    // straight chain, where it is ill-defined, every plane through the line fits).
    Eigen::SelfAdjointEigenSolver<Mat3> solver;
    solver.computeDirect(scatter);
    const Vec3 normal = solver.eigenvectors().col(0);
    double planarity = 0.0;
    for (int marker = 0; marker < kMarkerCount; ++marker) {
      planarity = std::max(planarity, std::abs(normal.dot(position(chain, marker) - centroid)));
    }
    if (!(planarity <= options_.planarity_tolerance)) return kInfiniteCost;
    return square(planarity / options_.planarity_sigma);
  }

  /// Same markers present, each within ambiguity_distance of its counterpart.
  bool sameIdentities(const Chain& x, const Chain& y) const {
    for (int marker = 0; marker < kMarkerCount; ++marker) {
      const int in_x = x.candidate[static_cast<size_t>(marker)];
      const int in_y = y.candidate[static_cast<size_t>(marker)];
      if ((in_x >= 0) != (in_y >= 0)) return false;
      if (in_x >= 0 && (position(x, marker) - position(y, marker)).norm() >
                           options_.ambiguity_distance) {
        return false;
      }
    }
    return true;
  }

  static double square(double x) { return x * x; }

  const GloveModel& glove_;
  std::span<const StereoCandidate> candidates_;
  const MatcherOptions& options_;
  const MarkerPrior* prior_;
  const MatcherScratch& scratch_;
  SearchMode mode_ = SearchMode::kFull;
  std::array<bool, kMarkerCount> required_ = kAllMarkers;
  const Exclusion* exclusion_ = nullptr;
  const Chain* different_from_ = nullptr;
  Chain best_;
};

/// Drops from `best` every marker that another chain of the same search, scoring within
/// ambiguity_margin of it, puts more than ambiguity_distance away: an identity the data do not
/// settle is left unreported rather than guessed.
void dropAmbiguousMarkers(ChainSearch& search, SearchMode mode,
                          std::span<const StereoCandidate> candidates,
                          const MatcherOptions& options, Chain& best) {
  std::array<bool, kMarkerCount> ambiguous{};
  for (int marker = 0; marker < kMarkerCount; ++marker) {
    const int index = best.candidate[static_cast<size_t>(marker)];
    if (index < 0) continue;
    const Exclusion exclusion{marker, candidates[static_cast<size_t>(index)].p_world,
                              options.ambiguity_distance};
    const Chain rival =
        search.run(mode, kAllMarkers, best.score - options.ambiguity_margin, &exclusion);
    ambiguous[static_cast<size_t>(marker)] = rival.found > 0;
  }
  for (int marker = 0; marker < kMarkerCount; ++marker) {
    if (ambiguous[static_cast<size_t>(marker)]) {
      best.candidate[static_cast<size_t>(marker)] = -1;
      --best.found;
    }
  }
}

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
      .positive("length_sigma", length_sigma)
      .positive("planarity_sigma", planarity_sigma)
      .positive("prior_gate", prior_gate)
      .positive("prior_sigma", prior_sigma)
      .positive("reprojection_sigma_px", reprojection_sigma_px)
      .nonNegative("marker_reward", marker_reward)
      .nonNegative("ambiguity_margin", ambiguity_margin)
      .nonNegative("ambiguity_distance", ambiguity_distance)
      .inRange("min_partial_markers", min_partial_markers, 2, 3);
  return checks.take();
}

int ChainMatch::foundCount() const {
  return static_cast<int>(std::count_if(candidate.begin(), candidate.end(),
                                        [](int index) { return index >= 0; }));
}

CandidateFocus candidateFocus(const GloveModel& glove, const MatcherOptions& options,
                              std::span<const Vec3> predicted_world) {
  return CandidateFocus{glove.link_lengths, options.length_tolerance, predicted_world, options.prior_gate};
}

ChainMatch matchChain(const GloveModel& glove, std::span<const StereoCandidate> candidates,
                      const MatcherOptions& options, const std::optional<MarkerPrior>& prior,
                      MatcherScratch& scratch) {
  scratch.usable.resize(candidates.size());
  for (size_t i = 0; i < candidates.size(); ++i) {
    scratch.usable[i] = candidates[i].p_world.allFinite() &&
                        std::isfinite(candidates[i].reprojection_rms_px);
  }
  const bool has_prior = usablePrior(prior);
  MarkerPrior gating_prior;
  bool every_marker_gated = has_prior;
  if (has_prior) {
    gating_prior = *prior;
    for (int marker = 0; marker < kMarkerCount; ++marker) {
      bool& valid = gating_prior.valid[static_cast<size_t>(marker)];
      valid = valid && gating_prior.positions[static_cast<size_t>(marker)].allFinite();
      every_marker_gated = every_marker_gated && valid;
    }
    gateByPrior(candidates, gating_prior, options, scratch);
  } else {
    for (std::vector<int>& gated : scratch.gated) gated.clear();
  }
  // The search takes a gated marker's candidates from its gate and an ungated one's from the
  // link neighbours of the marker before it: with every marker gated, the graph goes unused.
  if (!every_marker_gated) buildNeighbourGraph(glove, candidates, options, scratch);

  ChainSearch search(glove, candidates, options, has_prior ? &gating_prior : nullptr, scratch);
  constexpr std::array<std::array<bool, kMarkerCount>, 2> kTriplePatterns{
      std::array<bool, kMarkerCount>{true, true, true, false},
      std::array<bool, kMarkerCount>{false, true, true, true}};
  SearchMode mode = SearchMode::kFull;
  Chain best = search.run(mode);
  if (best.found < kMarkerCount) {
    if (has_prior) {
      mode = SearchMode::kPriorPartial;
      best = search.run(mode);
    } else {
      // Without a prior a triple is reported only when its lengths fit one reading and no other
      // triple (any pattern, any reading) comes within the ambiguity margin of it.
      const Chain base_side = search.run(SearchMode::kTriple, kTriplePatterns[0]);
      const Chain tip_side = search.run(SearchMode::kTriple, kTriplePatterns[1]);
      best = tip_side.score > base_side.score ? tip_side : base_side;
      if (best.found == 0 || !search.unambiguousTriple(best)) return ChainMatch{};
      mode = SearchMode::kTriple;
      for (const std::array<bool, kMarkerCount>& pattern : kTriplePatterns) {
        if (search.run(SearchMode::kTriple, pattern, best.score - options.ambiguity_margin,
                       nullptr, &best)
                .found > 0) {
          return ChainMatch{};
        }
      }
    }
  }
  // A triple has already been checked against every rival as a whole.
  if (best.found > 0 && mode != SearchMode::kTriple) {
    dropAmbiguousMarkers(search, mode, candidates, options, best);
  }
  const int fewest = has_prior ? options.min_partial_markers : kLinkCount;
  if (best.found < std::max(fewest, 1)) return ChainMatch{};

  ChainMatch match;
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
