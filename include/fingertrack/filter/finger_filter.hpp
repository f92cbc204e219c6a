#pragma once
// The finger filter (paper, section 5.4, extended with the pose; docs/filter.md): an EKF over
// the base pose, its velocities, the joint angles and their rates, fed with the matcher's 3-D
// markers, 2-D observations of markers seen by one camera only and the soft constraint
// β ≈ 2/3 α. It starts from the first full chain, carries the pose through occlusions and
// declares the track lost after lost_after_s without an accepted measurement.
//
// Everything after construction runs on the tracking path: no exceptions, no heap allocation,
// no NaN (a non-finite value or a covariance that is not positive definite resets to lost).
#include <array>
#include <cstdint>
#include <optional>
#include <span>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/validation.hpp"
#include "fingertrack/filter/ekf_update.hpp"
#include "fingertrack/filter/process_model.hpp"
#include "fingertrack/filter/state.hpp"
#include "fingertrack/model/glove.hpp"

namespace fingertrack {

enum class TrackingState {
  /// Not started, or reset; waiting for a full chain.
  kLost,
  /// The last step accepted at least one marker or image measurement.
  kTracking,
  /// No accepted measurement since the last one, for at most lost_after_s.
  kPredicting,
};

const char* toString(TrackingState state);

enum class JointConstraintUse {
  kNever,
  /// Only in steps where the tip marker p3 has neither a 3-D nor an image measurement (β is then
  /// unobservable).
  kWhenTipMissing,
  kAlways,
};

struct FilterOptions {
  ProcessModelOptions process;

  /// σ of each coordinate of a triangulated marker, metres.
  double marker_sigma = 0.00015;
  /// σ of each coordinate of a blob centroid, pixels.
  double image_sigma_px = 0.3;
  /// The noise the measurements and the motion actually have, for the published covariance only
  /// (docs/filter.md, "Reported covariance"): the gains keep the conservative noise above, the
  /// published covariance is those gains' error covariance under this noise. Metres, pixels;
  /// reported_process.joint_model is ignored (process.joint_model holds for both).
  double reported_marker_sigma = 0.00003;
  double reported_image_sigma_px = 0.07;
  ProcessModelOptions reported_process{.jerk_noise = 4.0,
                                       .angular_acceleration_noise = 1.2,
                                       .joint_model = JointModel::kConstantRate,
                                       .joint_acceleration_noise = 4.0,
                                       .joint_rate_noise = 1.2};
  /// The biological constraint β ≈ ratio · α and its σ.
  double joint_constraint_ratio = 2.0 / 3.0;
  double joint_constraint_sigma_deg = 5.0;
  JointConstraintUse joint_constraint = JointConstraintUse::kWhenTipMissing;

  /// Probability mass inside each chi-square gate (per marker, per image point, per group).
  double gate_probability = 0.9999;

  /// Initial standard deviations when a full chain starts the filter.
  double initial_position_sigma = 0.001;        // m
  double initial_velocity_sigma = 0.5;          // m/s
  double initial_acceleration_sigma = 10.0;     // m/s²
  double initial_orientation_sigma_deg = 5.0;   // per axis
  double initial_angular_velocity_sigma = 5.0;  // rad/s
  double initial_joint_angle_sigma_deg = 5.0;
  double initial_joint_rate_sigma = 5.0;        // rad/s
  /// A full chain whose link lengths are off by more than this does not start the filter, m.
  double start_length_tolerance = 0.005;

  /// Lost after this long without an accepted measurement, seconds.
  double lost_after_s = 0.1;
  /// Reset to lost after this many consecutive steps whose measurements were all rejected.
  int max_consecutive_rejected_steps = 5;
  /// Latency compensation: the output also holds the pose predicted this far ahead, seconds.
  double prediction_horizon_s = 0.05;

  /// reported_process with process's joint model.
  ProcessModelOptions reportedProcess() const;

  /// Keys as the fields are named, "process.…" for the process model.
  Violations validate() const;
};

/// A blob of one camera identified (through the prediction) as a marker seen by no other camera.
struct ImageObservation {
  CameraIndex camera = 0;
  int marker = 0;
  Vec2 pixel_px = Vec2::Zero();
};

inline constexpr int kMaxImageObservations = kMaxMeasurementRows / 2;

/// Everything measured in one frame set, as values with fixed capacity.
struct FrameMeasurements {
  TimeNs t = 0;
  /// Triangulated markers (world frame); only those with marker_found set are used.
  MarkerSet markers{Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  std::array<bool, kMarkerCount> marker_found{false, false, false, false};
  std::array<ImageObservation, kMaxImageObservations> image_points{};
  int image_point_count = 0;

  /// False (and nothing added) when the capacity is exhausted.
  bool addImagePoint(CameraIndex camera, int marker, const Vec2& pixel_px) noexcept;
  bool fullChain() const noexcept;
};

/// The filter's answer for one frame set.
struct FilterOutput {
  TimeNs t = 0;
  TrackingState state = TrackingState::kLost;
  /// Base frame (paper, equations 1–4) and joint angles.
  ChainPose pose;
  /// Fingertip hot spot pose (glove tipPose()).
  Pose3 tip = Pose3::Identity();
  /// Of p0, world frame, m/s.
  Vec3 velocity = Vec3::Zero();
  /// Of the base frame, expressed in the world frame, rad/s.
  Vec3 angular_velocity = Vec3::Zero();
  double alpha_rate = 0.0;
  double beta_rate = 0.0;
  MarkerSet markers{Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  /// Marker had an accepted 3-D or image measurement in this step.
  std::array<bool, kMarkerCount> marker_visible{false, false, false, false};
  /// Covariance of the tip position, world frame, m².
  Mat3 tip_position_covariance = Mat3::Zero();
  /// Covariance of δθ of the base orientation (right perturbation, so in the base frame: (0, 0)
  /// is the roll about the finger axis x), rad².
  Mat3 orientation_covariance = Mat3::Zero();
  /// The same pose extrapolated by the process model to predicted_t = t + horizon.
  TimeNs predicted_t = 0;
  ChainPose predicted_pose;
  Pose3 predicted_tip = Pose3::Identity();
};

/// What the filter did, cumulative since construction.
struct FilterCounters {
  std::int64_t starts = 0;
  std::int64_t start_refused = 0;
  std::int64_t markers_accepted = 0;
  std::int64_t markers_rejected = 0;
  std::int64_t image_points_accepted = 0;
  std::int64_t image_points_rejected = 0;
  /// Behind the camera, a camera index outside the rig, a marker index outside 0..3, non-finite.
  std::int64_t image_points_unusable = 0;
  /// Groups whose members passed their own gates but failed the joint gate.
  std::int64_t groups_rejected = 0;
  std::int64_t constraints_accepted = 0;
  std::int64_t constraints_rejected = 0;
  std::int64_t frames_out_of_order = 0;
  std::int64_t resets_timeout = 0;
  std::int64_t resets_rejections = 0;
  std::int64_t resets_numerical = 0;
};

class FingerFilter {
 public:
  /// Throws InputError("FilterOptions", …) for invalid options or glove (configuration time).
  FingerFilter(GloveModel glove, Rig rig, FilterOptions options = {});

  /// The whole lifecycle for one frame set: restart from a full chain when lost, otherwise
  /// predict to frame.t, update with the markers, the image points and (if configured) the joint
  /// constraint, and track the state. Frames older than the filter's time are ignored.
  FilterOutput step(const FrameMeasurements& frame) noexcept;

  // The pieces step() is made of, for tests and for callers with their own loop.

  /// Starts (or restarts) from a full chain. False when the chain is not plausible.
  bool start(const MarkerSet& markers, TimeNs t) noexcept;
  /// Propagates to t. False (nothing done) when lost or when t is older than the filter's time;
  /// resets to lost when more than lost_after_s passed since the last accepted measurement.
  bool predict(TimeNs t) noexcept;
  /// Returns how many markers were accepted.
  int updateMarkers(const MarkerSet& markers, const std::array<bool, kMarkerCount>& found) noexcept;
  /// Returns how many image points were accepted (at most kMaxImageObservations are used).
  int updateImagePoints(std::span<const ImageObservation> points) noexcept;
  bool updateJointConstraint() noexcept;
  void reset() noexcept;

  /// The matcher's prior: the markers extrapolated to t (the filter state is not changed).
  /// nullopt when lost.
  std::optional<MarkerSet> predictedMarkers(TimeNs t) const noexcept;
  /// Output at the filter's current time.
  FilterOutput output() const noexcept;

  TrackingState trackingState() const noexcept { return tracking_; }
  TimeNs time() const noexcept { return t_; }
  const FilterState& state() const noexcept { return x_; }
  /// The covariance the gain and the gates use (for the conservative design noise).
  const StateMatrix& covariance() const noexcept { return P_; }
  /// The covariance the output publishes: the same gains under the reported (actual) noise.
  const StateMatrix& reportedCovariance() const noexcept { return P_reported_; }
  const FilterCounters& counters() const noexcept { return counters_; }
  const FilterOptions& options() const noexcept { return options_; }
  const GloveModel& glove() const noexcept { return glove_; }

 private:
  struct Gates {
    double point = 0.0;
    double pixel = 0.0;
    double scalar = 0.0;
    /// Indexed by the number of rows of a group.
    std::array<double, kMaxMeasurementRows + 1> group{};
  };

  /// Gates and applies one assembled measurement group (markers or pixels), counting members as
  /// accepted or rejected; returns the members applied.
  int commitGroup(const ObservedGroup& group, int members,
                  const std::array<bool, kMarkerCount>& in_group, std::int64_t& accepted,
                  std::int64_t& rejected) noexcept;
  /// Applies an accepted group: correction into the state, checks; false after a numerical reset.
  bool applyCorrection(const StateVector& correction) noexcept;
  /// step() with the factorisation check of P deferred to its end.
  FilterOutput deferredStep(const FrameMeasurements& frame) noexcept;
  /// Finite state and a finite, positive diagonal of P; P positive definite unless deferred (the
  /// deferred factorisation at the end of step() also catches a non-finite entry off the
  /// diagonal: it reaches a pivot).
  bool healthy() const noexcept;
  void resetNumerical() noexcept;
  void markAccepted() noexcept;

  GloveModel glove_;
  Rig rig_;
  FilterOptions options_;
  Gates gates_;

  FilterState x_;
  StateMatrix P_ = StateMatrix::Identity();
  StateMatrix P_reported_ = StateMatrix::Identity();
  TimeNs t_ = 0;
  TimeNs last_accepted_t_ = 0;
  TrackingState tracking_ = TrackingState::kLost;
  int consecutive_rejected_steps_ = 0;
  std::array<bool, kMarkerCount> visible_{false, false, false, false};
  FilterCounters counters_;
  bool defer_factorization_check_ = false;
  /// Q for the dts of the last propagations (dt = 0: none yet). Two, because frame times in
  /// nanoseconds alternate between two dts at rates like 120 fps.
  struct NoiseCache {
    double dt = 0.0;
    ProcessNoise Q;
    ProcessNoise Q_reported;
  };
  std::array<NoiseCache, 2> noise_cache_{};
  size_t noise_cache_next_ = 0;
};

}  // namespace fingertrack
