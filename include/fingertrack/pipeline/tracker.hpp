#pragma once
// One tracking step per frame set, in data-flow order: the filter's prediction becomes the
// matcher's prior (as a value), the reconstruction runs, markers the chain did not identify are
// looked for as single-camera blobs near their predicted pixels, and the filter is updated.
// Only the filter keeps state.
#include <span>
#include <vector>

#include "fingertrack/filter/finger_filter.hpp"
#include "fingertrack/pipeline/reconstruction.hpp"

namespace fingertrack {

struct TrackerOptions {
  ReconstructionOptions reconstruction;
  FilterOptions filter;
  /// A blob this close to a marker's predicted pixel is that marker's single-camera observation.
  double image_association_px = 3.0;

  /// Keys "reconstruction.…", "filter.…" and the tracker's own.
  Violations validate() const;
};

struct TrackStep {
  Reconstruction reconstruction;
  FrameMeasurements measurements;
  FilterOutput filter;
};

class Tracker {
 public:
  /// Throws InputError for invalid options, glove or rig (configuration time).
  Tracker(Rig rig, GloveModel glove, TrackerOptions options = {});

  /// One image per camera, in rig order, taken at mid-exposure time t. Never throws.
  const TrackStep& process(TimeNs t, std::span<const ImageView> images);

  const FingerFilter& filter() const { return filter_; }

 private:
  void addSingleCameraObservations(const MarkerSet& predicted);

  TrackerOptions options_;
  Reconstructor reconstructor_;
  FingerFilter filter_;
  TrackStep step_;
  std::vector<std::vector<bool>> blob_used_;
};

}  // namespace fingertrack
