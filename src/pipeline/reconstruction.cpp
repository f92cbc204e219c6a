#include "fingertrack/pipeline/reconstruction.hpp"

#include <chrono>

namespace fingertrack {
namespace {

using Clock = std::chrono::steady_clock;

double microsecondsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::micro>(Clock::now() - start).count();
}

}  // namespace

Violations ReconstructionOptions::validate() const {
  Violations all;
  appendPrefixed(all, segment.validate(), "segment.");
  appendPrefixed(all, epipolar.validate(), "epipolar.");
  appendPrefixed(all, matcher.validate(), "matcher.");
  return all;
}

Reconstructor::Reconstructor(Rig rig, GloveModel glove, ReconstructionOptions options)
    : rig_(std::move(rig)), glove_(std::move(glove)), options_(std::move(options)) {
  throwIfInvalid("reconstruction options", options_.validate());
  throwIfInvalid("glove", glove_.validate());
  segment_scratch_.resize(static_cast<size_t>(rig_.cameraCount()));
}

void Reconstructor::process(std::span<const ImageView> images,
                            const std::optional<MarkerPrior>& prior, Reconstruction& out) {
  const size_t cameras = static_cast<size_t>(rig_.cameraCount());
  out.blobs.resize(cameras);
  out.points.resize(cameras);

  const auto start = Clock::now();
  for (size_t i = 0; i < cameras && i < images.size(); ++i) {
    segment(images[i], options_.segment, segment_scratch_[i], out.blobs[i]);
  }
  out.times.segment_us = microsecondsSince(start);
  processBlobs(prior, out);
}

void Reconstructor::processBlobs(const std::optional<MarkerPrior>& prior, Reconstruction& out) {
  const size_t cameras = static_cast<size_t>(rig_.cameraCount());
  out.blobs.resize(cameras);
  out.points.resize(cameras);
  const auto start = Clock::now();
  for (size_t i = 0; i < cameras; ++i) mask_.removeMasked(static_cast<CameraIndex>(i), out.blobs[i]);
  for (size_t i = 0; i < cameras; ++i) {
    centroids_.clear();
    for (const Blob& blob : out.blobs[i]) centroids_.push_back(blob.centroid_px);
    undistortPoints(rig_.camera(static_cast<CameraIndex>(i)).model, centroids_, out.points[i]);
  }
  findStereoCandidates(rig_, 0, 1, out.points[0], out.points[1], options_.epipolar, out.candidates);
  out.times.candidates_us = microsecondsSince(start);

  rematch(prior, out);
}

void Reconstructor::rematch(const std::optional<MarkerPrior>& prior, Reconstruction& out) {
  const auto start = Clock::now();
  out.chain = matchChain(glove_, out.candidates, options_.matcher, prior, matcher_scratch_);
  out.times.match_us = microsecondsSince(start);
}

}  // namespace fingertrack
