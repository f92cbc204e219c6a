#pragma once
// One tracking step per frame set, in data-flow order: the filter's prediction becomes the
// matcher's prior (as a value), the reconstruction runs, markers the chain did not identify are
// looked for as single-camera blobs near their predicted pixels, the filter is updated and the
// grab gesture read from its flexion. Only the filter (and the gesture's hysteresis) keep state.
#include <cstdint>
#include <span>
#include <vector>

#include "fingertrack/filter/finger_filter.hpp"
#include "fingertrack/gesture/grab_detector.hpp"
#include "fingertrack/pipeline/reconstruction.hpp"

namespace fingertrack {

struct TrackerOptions {
  ReconstructionOptions reconstruction;
  FilterOptions filter;
  /// A 10 ms dwell (1.2 frames at 120 fps): hysteresis already stops chatter, and the dwell only
  /// has to reject single-frame spikes, so a longer one would only add latency.
  GrabOptions grab{.grab_threshold_deg = 55.0, .release_threshold_deg = 40.0, .min_dwell_s = 0.01};
  /// A blob this close to a marker's predicted pixel is that marker's single-camera observation.
  double image_association_px = 3.0;

  /// Keys "reconstruction.…", "filter.…", "grab.…" and the tracker's own.
  Violations validate() const;
};

struct TrackStep {
  Reconstruction reconstruction;
  FrameMeasurements measurements;
  FilterOutput filter;
  GrabDetector::Output grab;
  /// Wall time of the filter step, microseconds.
  double filter_us = 0.0;
};

class Tracker {
 public:
  /// Throws InputError for invalid options, glove or rig (configuration time).
  Tracker(Rig rig, GloveModel glove, TrackerOptions options = {});

  /// One image per camera, in rig order, taken at mid-exposure time t. Never throws.
  const TrackStep& process(TimeNs t, std::span<const ImageView> images);
  /// The same step from blobs already segmented (one list per camera, in rig order): a recorded
  /// run replays through here to the same outputs bit for bit. Never throws.
  const TrackStep& processBlobs(TimeNs t, std::span<const std::vector<Blob>> blobs);

  /// Static reflections to ignore from the next step on (Reconstructor::setStaticMask).
  void setStaticMask(StaticMask mask) { reconstructor_.setStaticMask(std::move(mask)); }
  const StaticMask& staticMask() const { return reconstructor_.staticMask(); }

  const FingerFilter& filter() const { return filter_; }
  /// Times the filter was restarted because it rejected markers of a full chain.
  std::int64_t restartsOnDisagreement() const { return restarts_on_disagreement_; }

 private:
  const TrackStep& finishStep(TimeNs t, const std::optional<MarkerSet>& predicted,
                              const std::optional<MarkerPrior>& prior);
  void addSingleCameraObservations(const MarkerSet& predicted);

  TrackerOptions options_;
  Reconstructor reconstructor_;
  FingerFilter filter_;
  GrabDetector grab_;
  TrackStep step_;
  std::vector<std::vector<bool>> blob_used_;
  std::int64_t restarts_on_disagreement_ = 0;
};

}  // namespace fingertrack
