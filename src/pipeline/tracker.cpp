#include "fingertrack/pipeline/tracker.hpp"

#include <chrono>
#include <limits>

namespace fingertrack {

Violations TrackerOptions::validate() const {
  Violations all;
  appendPrefixed(all, reconstruction.validate(), "reconstruction.");
  appendPrefixed(all, filter.validate(), "filter.");
  appendPrefixed(all, grab.validate(), "grab.");
  Checks checks;
  checks.positive("image_association_px", image_association_px);
  appendPrefixed(all, checks.take(), "");
  return all;
}

Tracker::Tracker(Rig rig, GloveModel glove, TrackerOptions options)
    : options_((throwIfInvalid("tracker options", options.validate()), std::move(options))),
      reconstructor_(rig, glove, options_.reconstruction),
      filter_(glove, rig, options_.filter),
      grab_(options_.grab),
      blob_used_(static_cast<size_t>(rig.cameraCount())) {}

namespace {

std::optional<MarkerPrior> priorFrom(const std::optional<MarkerSet>& predicted) {
  std::optional<MarkerPrior> prior;
  if (predicted) {
    prior.emplace();
    prior->positions = *predicted;
    prior->valid = {true, true, true, true};
  }
  return prior;
}

}  // namespace

const TrackStep& Tracker::process(TimeNs t, std::span<const ImageView> images) {
  const std::optional<MarkerSet> predicted = filter_.predictedMarkers(t);
  const std::optional<MarkerPrior> prior = priorFrom(predicted);
  reconstructor_.process(images, prior, step_.reconstruction);
  return finishStep(t, predicted, prior);
}

const TrackStep& Tracker::processBlobs(TimeNs t, std::span<const std::vector<Blob>> blobs) {
  const std::optional<MarkerSet> predicted = filter_.predictedMarkers(t);
  const std::optional<MarkerPrior> prior = priorFrom(predicted);
  std::vector<std::vector<Blob>>& own = step_.reconstruction.blobs;
  own.resize(static_cast<size_t>(reconstructor_.rig().cameraCount()));
  for (size_t c = 0; c < own.size(); ++c) {
    if (c < blobs.size())
      own[c].assign(blobs[c].begin(), blobs[c].end());
    else
      own[c].clear();
  }
  step_.reconstruction.times.segment_us = 0.0;
  reconstructor_.processBlobs(prior, step_.reconstruction);
  return finishStep(t, predicted, prior);
}

const TrackStep& Tracker::finishStep(TimeNs t, const std::optional<MarkerSet>& predicted,
                                     const std::optional<MarkerPrior>& prior) {
  // A wrong prediction can gate the true chain away; the chain found without a prior is the
  // evidence that lets the filter recover. (Without a full chain the reconstructor has already
  // replaced the candidates near the prior by all of them.)
  if (prior && !step_.reconstruction.chain.full()) {
    const ChainMatch with_prior = step_.reconstruction.chain;
    reconstructor_.rematch(std::nullopt, step_.reconstruction);
    if (!step_.reconstruction.chain.full()) step_.reconstruction.chain = with_prior;
  }

  FrameMeasurements& m = step_.measurements;
  m = FrameMeasurements{};
  m.t = t;
  const ChainMatch& chain = step_.reconstruction.chain;
  bool all_measured = true;
  for (int k = 0; k < kMarkerCount; ++k) {
    const auto i = static_cast<size_t>(k);
    // An identified but unmeasurable marker (merged with a glint) is measured as a lost one.
    m.marker_found[i] = chain.found(k) && step_.reconstruction.measurable[i];
    if (m.marker_found[i]) m.markers[i] = chain.positions[i];
    all_measured = all_measured && m.marker_found[i];
  }
  if (predicted && !all_measured) addSingleCameraObservations(*predicted);
  const auto filter_start = std::chrono::steady_clock::now();
  const std::int64_t rejected_before = filter_.counters().markers_rejected;
  step_.filter = filter_.step(m);
  // A full chain is the strongest evidence the tracker gets: when the filter rejects most of one,
  // the filter, not the chain, has lost the finger, so it restarts from the chain. One rejected
  // marker is more likely a marker biased by a neighbouring glint, which the filter rightly drops.
  constexpr std::int64_t kRejectedMarkersForRestart = 2;
  if (all_measured &&
      filter_.counters().markers_rejected - rejected_before >= kRejectedMarkersForRestart &&
      filter_.start(m.markers, t)) {
    step_.filter = filter_.output();
    ++restarts_on_disagreement_;
  }
  step_.filter_us = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() -
                                                              filter_start).count();
  step_.grab = grab_.update(t, step_.filter.pose.alpha, step_.filter.tip.translation(),
                            step_.filter.state != TrackingState::kLost);
  return step_;
}

void Tracker::addSingleCameraObservations(const MarkerSet& predicted) {
  const Reconstruction& r = step_.reconstruction;
  const Rig& rig = reconstructor_.rig();
  for (size_t c = 0; c < blob_used_.size(); ++c) blob_used_[c].assign(r.blobs[c].size(), false);
  const FrameMeasurements& m = step_.measurements;
  for (int k = 0; k < kMarkerCount; ++k) {
    if (!m.marker_found[static_cast<size_t>(k)]) continue;
    const StereoCandidate& used = r.candidates[static_cast<size_t>(r.chain.candidate[static_cast<size_t>(k)])];
    blob_used_[static_cast<size_t>(used.camera_a)][static_cast<size_t>(used.blob_a)] = true;
    blob_used_[static_cast<size_t>(used.camera_b)][static_cast<size_t>(used.blob_b)] = true;
  }
  const double gate_sq = options_.image_association_px * options_.image_association_px;
  for (int k = 0; k < kMarkerCount; ++k) {
    if (m.marker_found[static_cast<size_t>(k)]) continue;
    for (CameraIndex c = 0; c < rig.cameraCount(); ++c) {
      const std::optional<Vec2> pixel = rig.project(c, predicted[static_cast<size_t>(k)]);
      if (!pixel) continue;
      const std::vector<Blob>& blobs = r.blobs[static_cast<size_t>(c)];
      double best = std::numeric_limits<double>::infinity();
      int best_blob = -1;
      for (size_t b = 0; b < blobs.size(); ++b) {
        if (blob_used_[static_cast<size_t>(c)][b]) continue;
        const double d2 = (blobs[b].centroid_px - *pixel).squaredNorm();
        if (d2 < best) {
          best = d2;
          best_blob = static_cast<int>(b);
        }
      }
      if (best_blob < 0 || best > gate_sq) continue;
      blob_used_[static_cast<size_t>(c)][static_cast<size_t>(best_blob)] = true;
      step_.measurements.addImagePoint(c, k, blobs[static_cast<size_t>(best_blob)].centroid_px);
    }
  }
}

}  // namespace fingertrack
