#pragma once
// The reconstruction stages of one frame set, composed in data-flow order:
// segmentation → undistortion → epipolar candidates → chain matcher. Stages take values and
// return values; the only memory kept between frames is scratch space and output capacity, so
// the steady state allocates nothing.
#include <optional>
#include <span>
#include <vector>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/image.hpp"
#include "fingertrack/matching/chain_matcher.hpp"
#include "fingertrack/model/glove.hpp"
#include "fingertrack/stereo/epipolar.hpp"
#include "fingertrack/vision/segmentation.hpp"
#include "fingertrack/vision/static_mask.hpp"

namespace fingertrack {

struct ReconstructionOptions {
  SegmentOptions segment;
  EpipolarOptions epipolar;
  MatcherOptions matcher;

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
  /// Runs only the chain matcher again on out's candidates, with another prior. Never throws.
  void rematch(const std::optional<MarkerPrior>& prior, Reconstruction& out);

  /// Blobs inside the mask's circles (static reflections) are dropped before candidates are
  /// formed, on both paths. An empty mask (the default) drops nothing.
  void setStaticMask(StaticMask mask) { mask_ = std::move(mask); }
  const StaticMask& staticMask() const { return mask_; }

  const Rig& rig() const { return rig_; }
  const GloveModel& glove() const { return glove_; }
  const ReconstructionOptions& options() const { return options_; }

 private:
  Rig rig_;
  GloveModel glove_;
  ReconstructionOptions options_;
  std::vector<SegmentScratch> segment_scratch_;
  std::vector<Vec2> centroids_;
  MatcherScratch matcher_scratch_;
  StaticMask mask_;
};

}  // namespace fingertrack
