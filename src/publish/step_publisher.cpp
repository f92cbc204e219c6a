#include "fingertrack/publish/step_publisher.hpp"

#include <algorithm>
#include <cmath>

namespace fingertrack {

StepPublisher::StepPublisher(LcmPublisher& publisher, GloveModel glove)
    : publisher_(publisher), glove_(std::move(glove)) {}

bool StepPublisher::publish(const TrackStep& step, const FrameMetadata& frame,
                            TimeNs pair_complete_ns) noexcept {
  toPose(step, frame, glove_, pose_);
  toPredictedPose(step, frame, glove_, predicted_);
  bool sent = publisher_.publish(kPoseChannel, pose_, pair_complete_ns);
  sent = publisher_.publish(kPredictedPoseChannel, predicted_) && sent;
  if (toGrabEvent(step, frame, glove_, grab_)) sent = publisher_.publish(kGrabChannel, grab_) && sent;
  return sent;
}

Violations CalibrationHealthOptions::validate() const {
  Checks checks;
  checks.atLeast("window", window, 1);
  checks.positive("tolerance_mm", tolerance_mm);
  return checks.take();
}

CalibrationHealth::CalibrationHealth(const GloveModel& glove, CalibrationHealthOptions options)
    : link_lengths_(glove.link_lengths), options_(options) {
  throwIfInvalid("CalibrationHealthOptions", options_.validate());
}

void CalibrationHealth::update(const FrameMeasurements& frame) noexcept {
  if (!frame.fullChain()) return;
  std::array<double, 3> residual_mm{};
  for (size_t link = 0; link < 3; ++link) {
    const double measured = (frame.markers[link + 1] - frame.markers[link]).norm();
    residual_mm[link] = (measured - link_lengths_[link]) * 1000.0;
    if (!std::isfinite(residual_mm[link])) return;
  }
  ++chains_;
  const double weight = 1.0 / static_cast<double>(std::min<std::int64_t>(chains_, options_.window));
  for (size_t link = 0; link < 3; ++link) {
    mean_square_mm2_[link] += weight * (residual_mm[link] * residual_mm[link] - mean_square_mm2_[link]);
  }
}

std::array<double, 3> CalibrationHealth::residualRmsMm() const noexcept {
  return {std::sqrt(mean_square_mm2_[0]), std::sqrt(mean_square_mm2_[1]),
          std::sqrt(mean_square_mm2_[2])};
}

bool CalibrationHealth::ok() const noexcept {
  const std::array<double, 3> rms = residualRmsMm();
  return std::all_of(rms.begin(), rms.end(), [&](double r) { return r <= options_.tolerance_mm; });
}

}  // namespace fingertrack
