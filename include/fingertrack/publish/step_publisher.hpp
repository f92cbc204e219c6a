#pragma once
// What the daemon publishes per frame set, and the calibration health it reports in
// FINGERTRACK_STATUS. Both run on the tracking path: no exceptions, no allocation, no NaN.
#include <array>
#include <cstdint>

#include "fingertrack/core/validation.hpp"
#include "fingertrack/filter/finger_filter.hpp"
#include "fingertrack/model/glove.hpp"
#include "fingertrack/pipeline/tracker.hpp"
#include "fingertrack/publish/lcm_publisher.hpp"
#include "fingertrack/publish/messages.hpp"

namespace fingertrack {

/// FINGERTRACK_POSE, FINGERTRACK_POSE_PREDICTED and, when the step fired one, FINGERTRACK_GRAB,
/// from message objects it keeps (so nothing is allocated per frame).
class StepPublisher {
 public:
  /// The publisher must outlive this object.
  StepPublisher(LcmPublisher& publisher, GloveModel glove);

  /// pair_complete_ns: host CLOCK_MONOTONIC when the frame set was complete in memory; the
  /// latency is measured on the current pose. False when any message could not be sent.
  bool publish(const TrackStep& step, const FrameMetadata& frame, TimeNs pair_complete_ns) noexcept;

  const pose_t& lastPose() const { return pose_; }
  const pose_t& lastPredictedPose() const { return predicted_; }

 private:
  LcmPublisher& publisher_;
  GloveModel glove_;
  pose_t pose_{};
  pose_t predicted_{};
  grab_event_t grab_{};
};

struct CalibrationHealthOptions {
  /// The running RMS averages over about this many full chains (exponential forgetting after a
  /// plain mean of the first ones).
  int window = 1000;
  /// calibration_ok while every link's RMS residual stays at or below this, mm. Triangulation
  /// noise alone (0.15 mm per coordinate) gives about 0.2 mm; a glove file or stereo extrinsics
  /// off by a millimetre show up here first.
  double tolerance_mm = 1.0;

  Violations validate() const;
};

/// Measured minus glove link lengths over the full chains the matcher found.
class CalibrationHealth {
 public:
  /// Throws InputError("CalibrationHealthOptions", …) for invalid options.
  CalibrationHealth(const GloveModel& glove, CalibrationHealthOptions options = {});

  /// Uses frame.markers when all four were found; ignores non-finite chains.
  void update(const FrameMeasurements& frame) noexcept;

  /// Running RMS of (measured − glove) per link p0p1, p1p2, p2p3, mm; zeros before any chain.
  std::array<double, 3> residualRmsMm() const noexcept;
  /// Every residual within tolerance_mm (true before any chain: nothing says otherwise).
  bool ok() const noexcept;
  std::int64_t chains() const noexcept { return chains_; }

 private:
  std::array<double, 3> link_lengths_;
  CalibrationHealthOptions options_;
  std::array<double, 3> mean_square_mm2_{0.0, 0.0, 0.0};
  std::int64_t chains_ = 0;
};

}  // namespace fingertrack
