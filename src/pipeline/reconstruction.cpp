#include "fingertrack/pipeline/reconstruction.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>

namespace fingertrack {
namespace {

using Clock = std::chrono::steady_clock;

double microsecondsSince(Clock::time_point start) {
  return std::chrono::duration<double, std::micro>(Clock::now() - start).count();
}

/// The gate's first-order radius (largest singular value of the projection's Jacobian times
/// prior_gate) grows by this much for the curvature of projection and lens over the gate's
/// 15 mm, which is about prior_gate / depth (1.5 % at 1 m): a wide margin costs only a few more
/// blobs inside the gates.
constexpr double kProjectionCurvatureMargin = 1.25;
/// A candidate's blob lies within its reprojection residual of the candidate's projection; its
/// RMS over two views is at most max_reprojection_px, so one view's residual at most √2 times.
constexpr double kTwoViewResidualBound = 1.4143;

double largestSingularValue(const Mat23& jacobian) {
  const Mat2 jjt = jacobian * jacobian.transpose();
  const double half_trace = 0.5 * jjt.trace();
  const double discriminant = std::max(0.0, half_trace * half_trace - jjt.determinant());
  return std::sqrt(half_trace + std::sqrt(discriminant));
}

}  // namespace

Violations ReconstructionOptions::validate() const {
  Violations all;
  appendPrefixed(all, segment.validate(), "segment.");
  appendPrefixed(all, epipolar.validate(), "epipolar.");
  appendPrefixed(all, matcher.validate(), "matcher.");
  Checks checks;
  checks.inRange("near_prior_relaxation", near_prior_relaxation, 1.0, 10.0);
  appendPrefixed(all, checks.take(), "");
  return all;
}

Reconstructor::Reconstructor(Rig rig, GloveModel glove, ReconstructionOptions options)
    : rig_(std::move(rig)), glove_(std::move(glove)), options_(std::move(options)) {
  throwIfInvalid("reconstruction options", options_.validate());
  throwIfInvalid("glove", glove_.validate());
  segment_scratch_.resize(static_cast<size_t>(rig_.cameraCount()));
  if (rig_.cameraCount() >= 2) stereo_pair_ = StereoPairGeometry(rig_, 0, 1);
  if (options_.segment_on_two_cores && rig_.cameraCount() == 2) {
    pair_segmenter_ = std::make_unique<PairSegmenter>();
  }
  const double relax = options_.near_prior_relaxation;
  relaxed_epipolar_ = options_.epipolar;
  relaxed_epipolar_.band_px *= relax;
  relaxed_epipolar_.max_reprojection_px *= relax;
  relaxed_matcher_ = options_.matcher;
  relaxed_matcher_.length_tolerance *= relax;
  relaxed_matcher_.planarity_tolerance *= relax;
}

void Reconstructor::process(std::span<const ImageView> images,
                            const std::optional<MarkerPrior>& prior, Reconstruction& out) {
  const size_t cameras = static_cast<size_t>(rig_.cameraCount());
  out.blobs.resize(cameras);
  out.points.resize(cameras);

  const auto start = Clock::now();
  if (pair_segmenter_ && images.size() >= 2) {
    pair_segmenter_->segment(images[0], images[1], options_.segment, out.blobs[0], out.blobs[1]);
  } else {
    for (size_t i = 0; i < cameras && i < images.size(); ++i) {
      segment(images[i], options_.segment, segment_scratch_[i], out.blobs[i]);
    }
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
  // The prior's chain is the one the full search would give (priorGatePx); the widened search
  // runs only where that has none, so frames with a full chain are as without the gating.
  const bool gated = options_.gate_candidates_by_prior && prior.has_value();
  double near_prior_match_us = 0.0;
  if (gated) {
    if (matchNearPrior(*prior, options_.epipolar, options_.matcher, out)) {
      out.times.candidates_us = microsecondsSince(start) - out.times.match_us;
      return;
    }
    near_prior_match_us = out.times.match_us;
    if (options_.near_prior_relaxation > 1.0) {
      if (matchNearPrior(*prior, relaxed_epipolar_, relaxed_matcher_, out)) {
        for (int k = 0; k < kMarkerCount; ++k) {
          const StereoCandidate& c = out.candidates[static_cast<size_t>(out.chain.candidate[static_cast<size_t>(k)])];
          out.measurable[static_cast<size_t>(k)] =
              c.epipolar_distance_px <= options_.epipolar.band_px &&
              c.reprojection_rms_px <= options_.epipolar.max_reprojection_px;
        }
        out.times.match_us += near_prior_match_us;
        out.times.candidates_us = microsecondsSince(start) - out.times.match_us;
        return;
      }
      near_prior_match_us += out.times.match_us;
    }
  }
  // No usable prior, or no full chain among the blobs near it: every pairing the matcher could
  // place, with or without the prior (a rematch without it is the tracker's recovery): those at
  // a link length from another and those near a predicted marker.
  MarkerSet focus_predicted{};
  int predicted_count = 0;
  if (prior) {
    for (int k = 0; k < kMarkerCount; ++k) {
      const Vec3& p = prior->positions[static_cast<size_t>(k)];
      if (prior->valid[static_cast<size_t>(k)] && p.allFinite()) focus_predicted[static_cast<size_t>(predicted_count++)] = p;
    }
  }
  const std::span<const Vec3> predicted(focus_predicted.data(), static_cast<size_t>(predicted_count));
  findStereoCandidates(stereo_pair_, out.points[0], out.points[1], options_.epipolar,
                       candidateFocus(glove_, options_.matcher, predicted), stereo_scratch_,
                       out.candidates);
  out.candidates_near_prior = false;
  out.times.candidates_us = microsecondsSince(start) - near_prior_match_us;
  rematch(prior, out);
  out.times.match_us += near_prior_match_us;
}

bool Reconstructor::matchNearPrior(const MarkerPrior& prior, const EpipolarOptions& epipolar,
                                   const MatcherOptions& matcher, Reconstruction& out) {
  const std::optional<double> gate_px = priorGatePx(prior, epipolar);
  out.times.match_us = 0.0;
  if (!gate_px) return false;
  findStereoCandidatesNearPrior(stereo_pair_, out.points[0], out.points[1], prior.positions,
                                *gate_px, epipolar, stereo_scratch_, out.candidates);
  out.candidates_near_prior = true;
  match(prior, matcher, out);
  return out.chain.full();
}

std::optional<double> Reconstructor::priorGatePx(const MarkerPrior& prior,
                                                 const EpipolarOptions& epipolar) const {
  if (rig_.cameraCount() < 2) return std::nullopt;
  double widest_px = 0.0;
  for (int marker = 0; marker < kMarkerCount; ++marker) {
    const Vec3& predicted = prior.positions[static_cast<size_t>(marker)];
    if (!prior.valid[static_cast<size_t>(marker)] || !predicted.allFinite()) return std::nullopt;
    for (CameraIndex c = 0; c < 2; ++c) {
      Mat23 jacobian;
      // The gate's ball must lie in front of the camera for the first-order radius to hold.
      const double depth =
          (rig_.camera(c).T_world_cam.inverse() * predicted).z() - options_.matcher.prior_gate;
      if (!(depth > epipolar.min_depth) || !rig_.project(c, predicted, &jacobian)) {
        return std::nullopt;
      }
      widest_px = std::max(widest_px, largestSingularValue(jacobian) * options_.matcher.prior_gate);
    }
  }
  const double gate_px = kProjectionCurvatureMargin * widest_px +
                         kTwoViewResidualBound * epipolar.max_reprojection_px;
  return std::isfinite(gate_px) ? std::optional<double>(gate_px) : std::nullopt;
}

void Reconstructor::rematch(const std::optional<MarkerPrior>& prior, Reconstruction& out) {
  match(prior, options_.matcher, out);
}

void Reconstructor::match(const std::optional<MarkerPrior>& prior, const MatcherOptions& matcher,
                          Reconstruction& out) {
  const auto start = Clock::now();
  out.chain = matchChain(glove_, out.candidates, matcher, prior, matcher_scratch_);
  out.measurable = {true, true, true, true};
  out.times.match_us = microsecondsSince(start);
}

}  // namespace fingertrack
