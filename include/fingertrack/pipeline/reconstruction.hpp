#pragma once
// The reconstruction stages of one frame set, composed in data-flow order:
// segmentation → undistortion → epipolar candidates → chain matcher. Stages take values and
// return values; the only memory kept between frames is scratch space and output capacity, so
// the steady state allocates nothing.
#include <array>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/image.hpp"
#include "fingertrack/matching/chain_matcher.hpp"
#include "fingertrack/model/glove.hpp"
#include "fingertrack/stereo/epipolar.hpp"
#include "fingertrack/vision/pair_segmenter.hpp"
#include "fingertrack/vision/segmentation.hpp"
#include "fingertrack/vision/static_mask.hpp"

namespace fingertrack {

struct ReconstructionOptions {
  SegmentOptions segment;
  EpipolarOptions epipolar;
  MatcherOptions matcher;
  /// With a prior for all four markers, pair only the blobs near the predicted markers'
  /// reprojections (findStereoCandidatesNearPrior), in gates wide enough to keep every candidate
  /// within the matcher's prior_gate of a prediction, so the chain is the one the full search
  /// would give; the full search runs when no full chain is found there. False: always the full
  /// search (the same chains, more candidates).
  bool gate_candidates_by_prior = true;
  /// When that finds no full chain, the blobs near the prior are searched once more with the
  /// epipolar band, the reprojection limit and the matcher's length and planarity tolerances
  /// widened by this factor: a glint merged with a marker pulls its centroid 2–3 px, out of the
  /// band, and only the prior makes such a wide search safe (few blobs, all gated by it). The
  /// full search follows if that fails too. 1: no second search.
  double near_prior_relaxation = 2.0;
  /// Segment a stereo pair's two images at the same time, image 1 on a worker thread that the
  /// reconstructor starts once (PairSegmenter); the same blobs as on one core.
  bool segment_on_two_cores = false;

  /// Violations keyed "segment.…", "epipolar.…", "matcher.…".
  Violations validate() const;
};

/// Wall time of each stage for one frame set, microseconds.
struct StageTimes {
  double segment_us = 0.0;
  double candidates_us = 0.0;
  double match_us = 0.0;
};

struct Reconstruction {
  /// Per camera index.
  std::vector<std::vector<Blob>> blobs;
  std::vector<std::vector<ImagePoint>> points;
  /// Candidates between cameras 0 and 1 (the stereo pair).
  std::vector<StereoCandidate> candidates;
  /// Whether `candidates` is only the subset near the prior's predicted markers (its chain was
  /// full); false after the full search.
  bool candidates_near_prior = false;
  /// Per marker of `chain`: its candidate keeps the epipolar band and reprojection limit of the
  /// options. False only for a marker the widened search found (a centroid pulled by a merged
  /// glint): its identity is known, its position too biased to measure.
  std::array<bool, kMarkerCount> measurable{true, true, true, true};
  ChainMatch chain;
  StageTimes times;
};

class Reconstructor {
 public:
  /// Throws InputError when the options are invalid (configuration time, never per frame).
  Reconstructor(Rig rig, GloveModel glove, ReconstructionOptions options = {});

  /// One image per camera of the rig, in rig order. Never throws.
  void process(std::span<const ImageView> images, const std::optional<MarkerPrior>& prior,
               Reconstruction& out);
  /// The stages after segmentation, on the blobs already in out.blobs (one list per camera):
  /// a recorded run replays from here. Never throws.
  void processBlobs(const std::optional<MarkerPrior>& prior, Reconstruction& out);
  /// Runs only the chain matcher again on out's candidates, with another prior (on the subset
  /// near the old prior when out.candidates_near_prior). Never throws.
  void rematch(const std::optional<MarkerPrior>& prior, Reconstruction& out);

  /// Half-width in pixels of the gates around a prior's reprojected markers that keeps every
  /// candidate the matcher's prior_gate admits; nullopt when the prior does not predict all four
  /// markers in front of both cameras (then only the full search is exact).
  std::optional<double> priorGatePx(const MarkerPrior& prior,
                                    const EpipolarOptions& epipolar) const;

  /// Blobs inside the mask's circles (static reflections) are dropped before candidates are
  /// formed, on both paths. An empty mask (the default) drops nothing.
  void setStaticMask(StaticMask mask) { mask_ = std::move(mask); }
  const StaticMask& staticMask() const { return mask_; }

  const Rig& rig() const { return rig_; }
  const GloveModel& glove() const { return glove_; }
  const ReconstructionOptions& options() const { return options_; }

 private:
  Rig rig_;
  /// Cameras 0 and 1 (poses inverted, epipolar basis), built once instead of per frame.
  StereoPairGeometry stereo_pair_;
  GloveModel glove_;
  /// The search among the blobs near the prior; false when it found no full chain.
  bool matchNearPrior(const MarkerPrior& prior, const EpipolarOptions& epipolar,
                      const MatcherOptions& matcher, Reconstruction& out);
  void match(const std::optional<MarkerPrior>& prior, const MatcherOptions& matcher,
             Reconstruction& out);

  ReconstructionOptions options_;
  /// options_ widened by near_prior_relaxation.
  EpipolarOptions relaxed_epipolar_;
  MatcherOptions relaxed_matcher_;
  std::vector<SegmentScratch> segment_scratch_;
  /// Only with segment_on_two_cores and two cameras.
  std::unique_ptr<PairSegmenter> pair_segmenter_;
  std::vector<Vec2> centroids_;
  StereoScratch stereo_scratch_;
  MatcherScratch matcher_scratch_;
  StaticMask mask_;
};

}  // namespace fingertrack
