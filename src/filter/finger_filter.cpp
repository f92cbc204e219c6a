#include "fingertrack/filter/finger_filter.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

#include "fingertrack/filter/measurement_models.hpp"

namespace fingertrack {
namespace {

constexpr double kSecondsPerNs = 1e-9;

double secondsBetween(TimeNs from, TimeNs to) { return static_cast<double>(to - from) * kSecondsPerNs; }

TimeNs toNs(double seconds) { return static_cast<TimeNs>(std::llround(seconds / kSecondsPerNs)); }

using ObservedMatrix = Eigen::Matrix<double, kObservedDim, kObservedDim>;

// The member's own gate: its residual against its marginal innovation covariance, with
// P_observed = P restricted to kObservedStates (the only columns where H is not zero).
template <int Rows>
bool passesOwnGate(const ObservedMatrix& P_observed, const MeasurementPrediction<Rows>& prediction,
                   const Eigen::Matrix<double, Rows, 1>& measured, double sigma, double gate) {
  const Eigen::Matrix<double, Rows, kObservedDim> H = prediction.H(Eigen::all, kObservedStates);
  Eigen::Matrix<double, Rows, Rows> S = H * P_observed * H.transpose();
  S.diagonal().array() += sigma * sigma;
  const Eigen::LLT<Eigen::Matrix<double, Rows, Rows>> llt(S);
  if (llt.info() != Eigen::Success) return false;
  const double chi_square = (llt.matrixL().solve(measured - prediction.z)).squaredNorm();
  return chi_square <= gate;
}

bool plausibleChain(const GloveModel& glove, const MarkerSet& markers, double tolerance) {
  for (const Vec3& marker : markers) {
    if (!marker.allFinite()) return false;
  }
  for (size_t link = 0; link < 3; ++link) {
    const double length = (markers[link + 1] - markers[link]).norm();
    if (!(std::abs(length - glove.link_lengths[link]) <= tolerance)) return false;
  }
  return true;
}

}  // namespace

const char* toString(TrackingState state) {
  switch (state) {
    case TrackingState::kLost: return "lost";
    case TrackingState::kTracking: return "tracking";
    case TrackingState::kPredicting: return "predicting";
  }
  return "unknown";
}

Violations FilterOptions::validate() const {
  Checks checks;
  for (Violation v : process.validate()) checks.require(false, "process." + v.key, v.value, v.rule);
  for (Violation v : reported_process.validate()) {
    checks.require(false, "reported_process." + v.key, v.value, v.rule);
  }
  checks.positive("marker_sigma", marker_sigma);
  checks.positive("image_sigma_px", image_sigma_px);
  checks.positive("reported_marker_sigma", reported_marker_sigma);
  checks.positive("reported_image_sigma_px", reported_image_sigma_px);
  checks.inRange("joint_constraint_ratio", joint_constraint_ratio, 0.0, 2.0);
  checks.positive("joint_constraint_sigma_deg", joint_constraint_sigma_deg);
  checks.require(std::isfinite(gate_probability) && gate_probability > 0.5 &&
                     gate_probability < 1.0 - 1e-12,
                 "gate_probability", formatValue(gate_probability), "must be in (0.5, 1 - 1e-12)");
  checks.positive("initial_position_sigma", initial_position_sigma);
  checks.positive("initial_velocity_sigma", initial_velocity_sigma);
  checks.positive("initial_acceleration_sigma", initial_acceleration_sigma);
  checks.positive("initial_orientation_sigma_deg", initial_orientation_sigma_deg);
  checks.positive("initial_angular_velocity_sigma", initial_angular_velocity_sigma);
  checks.positive("initial_joint_angle_sigma_deg", initial_joint_angle_sigma_deg);
  checks.positive("initial_joint_rate_sigma", initial_joint_rate_sigma);
  checks.positive("start_length_tolerance", start_length_tolerance);
  checks.require(std::isfinite(lost_after_s) && lost_after_s > 0.0 && lost_after_s <= 10.0,
                 "lost_after_s", formatValue(lost_after_s), "must be in (0, 10] s");
  checks.atLeast("max_consecutive_rejected_steps", max_consecutive_rejected_steps, 1);
  checks.inRange("prediction_horizon_s", prediction_horizon_s, 0.0, 1.0);
  return checks.take();
}

ProcessModelOptions FilterOptions::reportedProcess() const {
  ProcessModelOptions reported = reported_process;
  reported.joint_model = process.joint_model;
  return reported;
}

bool FrameMeasurements::addImagePoint(CameraIndex camera, int marker, const Vec2& pixel_px) noexcept {
  if (image_point_count >= kMaxImageObservations) return false;
  image_points[static_cast<size_t>(image_point_count++)] = {camera, marker, pixel_px};
  return true;
}

bool FrameMeasurements::fullChain() const noexcept {
  return std::all_of(marker_found.begin(), marker_found.end(), [](bool found) { return found; });
}

FingerFilter::FingerFilter(GloveModel glove, Rig rig, FilterOptions options)
    : glove_(std::move(glove)), rig_(std::move(rig)), options_(std::move(options)) {
  throwIfInvalid("GloveModel", glove_.validate());
  throwIfInvalid("FilterOptions", options_.validate());
  const double p = options_.gate_probability;
  gates_.point = chiSquareQuantile(p, 3);
  gates_.pixel = chiSquareQuantile(p, 2);
  gates_.scalar = chiSquareQuantile(p, 1);
  for (int rows = 1; rows <= kMaxMeasurementRows; ++rows) {
    gates_.group[static_cast<size_t>(rows)] = chiSquareQuantile(p, rows);
  }
  reset();
}

void FingerFilter::reset() noexcept {
  using I = StateIndex;
  tracking_ = TrackingState::kLost;
  consecutive_rejected_steps_ = 0;
  visible_.fill(false);
  x_ = FilterState{};
  const FilterOptions& o = options_;
  StateVector sigma;
  sigma.segment<3>(I::kPosition).setConstant(o.initial_position_sigma);
  sigma.segment<3>(I::kVelocity).setConstant(o.initial_velocity_sigma);
  sigma.segment<3>(I::kAcceleration).setConstant(o.initial_acceleration_sigma);
  sigma.segment<3>(I::kOrientation).setConstant(degToRad(o.initial_orientation_sigma_deg));
  sigma.segment<3>(I::kAngularVelocity).setConstant(o.initial_angular_velocity_sigma);
  sigma.segment<2>(I::kAlpha).setConstant(degToRad(o.initial_joint_angle_sigma_deg));
  sigma.segment<2>(I::kAlphaRate).setConstant(o.initial_joint_rate_sigma);
  P_ = sigma.array().square().matrix().asDiagonal();
  P_reported_ = P_;
}

bool FingerFilter::start(const MarkerSet& markers, TimeNs t) noexcept {
  if (!plausibleChain(glove_, markers, options_.start_length_tolerance)) {
    ++counters_.start_refused;
    return false;
  }
  reset();
  x_ = stateAtRest(chainPoseFromMarkers(markers));
  if (!healthy()) {
    resetNumerical();
    return false;
  }
  t_ = t;
  last_accepted_t_ = t;
  tracking_ = TrackingState::kTracking;
  visible_.fill(true);
  ++counters_.starts;
  return true;
}

bool FingerFilter::predict(TimeNs t) noexcept {
  if (tracking_ == TrackingState::kLost || t < t_) return false;
  if (secondsBetween(last_accepted_t_, t) > options_.lost_after_s) {
    ++counters_.resets_timeout;
    reset();
    return false;
  }
  const double dt = secondsBetween(t_, t);
  if (dt > 0.0) {
    // Frames mostly come at a fixed rate and Q only depends on dt.
    const NoiseCache* noise = nullptr;
    for (const NoiseCache& cached : noise_cache_) {
      if (cached.dt == dt) noise = &cached;
    }
    if (!noise) {
      NoiseCache& slot = noise_cache_[noise_cache_next_];
      noise_cache_next_ = (noise_cache_next_ + 1) % noise_cache_.size();
      slot.Q = processNoiseBlocks(options_.process, dt);
      slot.Q_reported = processNoiseBlocks(options_.reportedProcess(), dt);
      slot.dt = dt;
      noise = &slot;
    }
    const ProcessTransition transition = processTransition(x_, dt, options_.process.joint_model);
    propagateCovariance(transition, noise->Q, P_);
    propagateCovariance(transition, noise->Q_reported, P_reported_);
    x_ = propagateState(x_, dt, options_.process.joint_model);
  }
  t_ = t;
  tracking_ = TrackingState::kPredicting;
  visible_.fill(false);
  if (!healthy()) {
    resetNumerical();
    return false;
  }
  return true;
}

int FingerFilter::updateMarkers(const MarkerSet& markers,
                                const std::array<bool, kMarkerCount>& found) noexcept {
  if (tracking_ == TrackingState::kLost) return 0;
  const auto predictions = predictMarkers(glove_, x_);
  const double sigma = options_.marker_sigma;
  const double reported_variance = options_.reported_marker_sigma * options_.reported_marker_sigma;
  const ObservedMatrix P_observed = observedCovariance(P_);
  ObservedGroup group;
  int members = 0;
  std::array<bool, kMarkerCount> in_group{false, false, false, false};
  for (size_t i = 0; i < kMarkerCount; ++i) {
    if (!found[i]) continue;
    if (markers[i].allFinite() &&
        passesOwnGate(P_observed, predictions[i], markers[i], sigma, gates_.point)) {
      group.add(predictions[i].H, Vec3(markers[i] - predictions[i].z), sigma * sigma, reported_variance);
      ++members;
      in_group[i] = true;
    } else {
      ++counters_.markers_rejected;
    }
  }
  return commitGroup(group, members, in_group, counters_.markers_accepted, counters_.markers_rejected);
}

int FingerFilter::updateImagePoints(std::span<const ImageObservation> points) noexcept {
  if (tracking_ == TrackingState::kLost || points.empty()) return 0;
  const auto predictions = predictMarkers(glove_, x_);
  const double sigma = options_.image_sigma_px;
  const double reported_variance = options_.reported_image_sigma_px * options_.reported_image_sigma_px;
  const ObservedMatrix P_observed = observedCovariance(P_);
  ObservedGroup group;
  int members = 0;
  std::array<bool, kMarkerCount> in_group{false, false, false, false};
  const size_t count = std::min(points.size(), static_cast<size_t>(kMaxImageObservations));
  counters_.image_points_unusable += static_cast<std::int64_t>(points.size() - count);
  for (size_t k = 0; k < count; ++k) {
    const ImageObservation& point = points[k];
    if (point.marker < 0 || point.marker >= kMarkerCount || !point.pixel_px.allFinite()) {
      ++counters_.image_points_unusable;
      continue;
    }
    const size_t marker = static_cast<size_t>(point.marker);
    const std::optional<PixelPrediction> pixel = predictPixel(rig_, point.camera, predictions[marker]);
    if (!pixel) {
      ++counters_.image_points_unusable;
      continue;
    }
    if (passesOwnGate(P_observed, *pixel, point.pixel_px, sigma, gates_.pixel)) {
      group.add(pixel->H, Vec2(point.pixel_px - pixel->z), sigma * sigma, reported_variance);
      ++members;
      in_group[marker] = true;
    } else {
      ++counters_.image_points_rejected;
    }
  }
  return commitGroup(group, members, in_group, counters_.image_points_accepted, counters_.image_points_rejected);
}

bool FingerFilter::updateJointConstraint() noexcept {
  if (tracking_ == TrackingState::kLost) return false;
  // The constraint is observed as exactly zero; its σ expresses how far fingers deviate from it.
  const ScalarPrediction constraint = predictJointConstraint(x_, options_.joint_constraint_ratio);
  const double sigma = degToRad(options_.joint_constraint_sigma_deg);
  ObservedGroup group;
  group.add(constraint.H, Eigen::Matrix<double, 1, 1>(-constraint.z), sigma * sigma);
  StateVector correction;
  const UpdateOutcome outcome = josephUpdate(P_, group, gates_.scalar, correction, &P_reported_);
  if (!outcome.accepted) {
    ++counters_.constraints_rejected;
    return false;
  }
  if (!applyCorrection(correction)) return false;
  ++counters_.constraints_accepted;
  return true;
}

FilterOutput FingerFilter::step(const FrameMeasurements& frame) noexcept {
  // Within a step the pieces check finiteness and the diagonal of P (cheap, and enough to keep
  // NaN out); the Cholesky factorisation runs once, on the covariance the step publishes.
  defer_factorization_check_ = true;
  const FilterOutput out = deferredStep(frame);
  defer_factorization_check_ = false;
  return out;
}

FilterOutput FingerFilter::deferredStep(const FrameMeasurements& frame) noexcept {
  if (tracking_ != TrackingState::kLost) {
    if (frame.t < t_) {
      ++counters_.frames_out_of_order;
      return output();
    }
    predict(frame.t);
  }
  if (tracking_ == TrackingState::kLost) {
    if (frame.fullChain()) start(frame.markers, frame.t);
    if (tracking_ == TrackingState::kLost) t_ = frame.t;
    return output();
  }

  const int offered = static_cast<int>(std::count(frame.marker_found.begin(), frame.marker_found.end(), true)) +
                      frame.image_point_count;
  int accepted = updateMarkers(frame.markers, frame.marker_found);
  accepted += updateImagePoints(std::span<const ImageObservation>(
      frame.image_points.data(), static_cast<size_t>(std::clamp(frame.image_point_count, 0, kMaxImageObservations))));
  const JointConstraintUse use = options_.joint_constraint;
  if (use == JointConstraintUse::kAlways || (use == JointConstraintUse::kWhenTipMissing && !visible_[3])) {
    updateJointConstraint();
  }

  if (tracking_ != TrackingState::kLost) {
    if (accepted > 0) {
      consecutive_rejected_steps_ = 0;
    } else if (offered > 0 && ++consecutive_rejected_steps_ >= options_.max_consecutive_rejected_steps) {
      ++counters_.resets_rejections;
      reset();
    }
  }
  if (tracking_ != TrackingState::kLost && !(positiveDefinite(P_) && positiveDefinite(P_reported_))) {
    resetNumerical();
  }
  if (tracking_ == TrackingState::kLost && frame.fullChain()) start(frame.markers, frame.t);
  return output();
}

std::optional<MarkerSet> FingerFilter::predictedMarkers(TimeNs t) const noexcept {
  if (tracking_ == TrackingState::kLost) return std::nullopt;
  const double dt = std::max(0.0, secondsBetween(t_, t));
  return markerPositions(glove_, chainPose(propagateState(x_, dt, options_.process.joint_model)));
}

FilterOutput FingerFilter::output() const noexcept {
  FilterOutput out;
  out.t = t_;
  out.state = tracking_;
  out.predicted_t = t_ + toNs(options_.prediction_horizon_s);
  if (tracking_ == TrackingState::kLost) return out;
  using I = StateIndex;
  out.pose = chainPose(x_);
  out.tip = tipPose(glove_, out.pose);
  out.velocity = x_.velocity;
  out.angular_velocity = out.pose.T_world_base.linear() * x_.angular_velocity;
  out.alpha_rate = x_.alpha_rate;
  out.beta_rate = x_.beta_rate;
  out.markers = markerPositions(glove_, out.pose);
  out.marker_visible = visible_;
  const PointPrediction tip = predictTipPosition(out.pose, out.markers, out.tip.translation());
  const Eigen::Matrix<double, 3, kObservedDim> tip_H = tip.H(Eigen::all, kObservedStates);
  const Mat3 tip_covariance = tip_H * observedCovariance(P_reported_) * tip_H.transpose();
  // Exactly symmetric, whatever the rounding of the product.
  out.tip_position_covariance = 0.5 * (tip_covariance + tip_covariance.transpose());
  out.orientation_covariance = P_reported_.block<3, 3>(I::kOrientation, I::kOrientation);
  out.predicted_pose =
      chainPose(propagateState(x_, options_.prediction_horizon_s, options_.process.joint_model));
  out.predicted_tip = tipPose(glove_, out.predicted_pose);
  return out;
}

int FingerFilter::commitGroup(const ObservedGroup& group, int members,
                              const std::array<bool, kMarkerCount>& in_group,
                              std::int64_t& accepted, std::int64_t& rejected) noexcept {
  if (members == 0) return 0;
  StateVector correction;
  const UpdateOutcome outcome =
      josephUpdate(P_, group, gates_.group[static_cast<size_t>(group.rows)], correction, &P_reported_);
  if (!outcome.accepted) {
    ++counters_.groups_rejected;
    rejected += members;
    return 0;
  }
  if (!applyCorrection(correction)) return 0;
  accepted += members;
  for (size_t i = 0; i < kMarkerCount; ++i) visible_[i] = visible_[i] || in_group[i];
  markAccepted();
  return members;
}

bool FingerFilter::applyCorrection(const StateVector& correction) noexcept {
  x_ = boxplus(x_, correction);
  if (healthy()) return true;
  resetNumerical();
  return false;
}

bool FingerFilter::healthy() const noexcept {
  for (const StateMatrix* P : {&P_, &P_reported_}) {
    const auto diagonal = P->diagonal().array();
    if (!(diagonal > 0.0).all() || !diagonal.isFinite().all()) return false;
  }
  if (!x_.allFinite()) return false;
  return defer_factorization_check_ || (positiveDefinite(P_) && positiveDefinite(P_reported_));
}


void FingerFilter::resetNumerical() noexcept {
  ++counters_.resets_numerical;
  reset();
}

void FingerFilter::markAccepted() noexcept {
  tracking_ = TrackingState::kTracking;
  last_accepted_t_ = t_;
}

}  // namespace fingertrack
