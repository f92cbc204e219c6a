#include "fingertrack/publish/messages.hpp"

#include <algorithm>
#include <cmath>

#include "fingertrack/publish/pose_extrapolation.hpp"

namespace fingertrack {
namespace {

void write(const Vec3& v, double out[3]) {
  for (int i = 0; i < 3; ++i) out[i] = v[i];
}

void write(const Mat3& m, double out[3][3]) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out[r][c] = m(r, c);
  }
}

void writeRotation(const Pose3& pose, double out[4]) {
  const Quat q(pose.rotation());
  out[0] = q.w();
  out[1] = q.x();
  out[2] = q.y();
  out[3] = q.z();
}

/// The pose fields of pose_t (everything but the header and the grab fields).
void clearPose(pose_t& out) noexcept {
  auto zero = [](auto& array) { std::fill(std::begin(array), std::end(array), 0.0); };
  zero(out.tip_position);
  zero(out.base_position);
  zero(out.velocity);
  zero(out.angular_velocity);
  for (auto& marker : out.markers) zero(marker);
  for (auto& row : out.tip_position_covariance) zero(row);
  for (auto& row : out.orientation_covariance) zero(row);
  zero(out.tip_orientation);
  zero(out.base_orientation);
  out.tip_orientation[0] = 1.0;
  out.base_orientation[0] = 1.0;
  out.alpha = 0.0;
  out.beta = 0.0;
  std::fill(std::begin(out.marker_visible), std::end(out.marker_visible), false);
}

bool allFinite(const pose_t& p) noexcept {
  bool finite = std::isfinite(p.alpha) && std::isfinite(p.beta);
  auto check = [&finite](const auto& array) {
    for (double v : array) finite = finite && std::isfinite(v);
  };
  check(p.tip_position);
  check(p.tip_orientation);
  check(p.base_position);
  check(p.base_orientation);
  check(p.velocity);
  check(p.angular_velocity);
  for (const auto& marker : p.markers) check(marker);
  for (const auto& row : p.tip_position_covariance) check(row);
  for (const auto& row : p.orientation_covariance) check(row);
  return finite;
}

double finiteOrZero(double v) noexcept { return std::isfinite(v) ? v : 0.0; }

/// Header and grab fields; the pose fields are cleared (LOST) and filled by the caller.
void startPose(const TrackStep& step, std::int64_t utime, const FrameMetadata& frame,
               const GloveModel& glove, pose_t& out) noexcept {
  out.utime = utime;
  out.sequence = frame.sequence;
  out.glove_id = glove.glove_id;
  out.handedness = toLcm(glove.handedness);
  out.tracking_state = toLcm(step.filter.state);
  out.grabbing = step.grab.grabbing;
  out.grab_strength = std::clamp(finiteOrZero(step.grab.strength), 0.0, 1.0);
  clearPose(out);
}

/// Shared by the current and the predicted pose: they differ in pose, tip and markers.
void fillPose(const FilterOutput& filter, const ChainPose& pose, const Pose3& tip,
              const MarkerSet& markers, pose_t& out) noexcept {
  write(tip.translation(), out.tip_position);
  writeRotation(tip, out.tip_orientation);
  write(pose.T_world_base.translation(), out.base_position);
  writeRotation(pose.T_world_base, out.base_orientation);
  write(filter.velocity, out.velocity);
  write(filter.angular_velocity, out.angular_velocity);
  out.alpha = pose.alpha;
  out.beta = pose.beta;
  for (int m = 0; m < kMarkerCount; ++m) {
    write(markers[static_cast<size_t>(m)], out.markers[m]);
    out.marker_visible[m] = filter.marker_visible[static_cast<size_t>(m)];
  }
  write(filter.tip_position_covariance, out.tip_position_covariance);
  write(filter.orientation_covariance, out.orientation_covariance);
}

void demoteIfNonFinite(pose_t& out) noexcept {
  if (!allFinite(out)) {
    out.tracking_state = pose_t::LOST;
    clearPose(out);
  }
}

/// The time the filter's output holds for: its own unless lost (then it holds nothing).
TimeNs poseTime(const TrackStep& step, const FrameMetadata& frame) noexcept {
  return step.filter.state == TrackingState::kLost ? frame.t_ns : step.filter.t;
}

}  // namespace

std::int64_t toUtime(TimeNs t_ns, TimeNs wall_offset_ns) noexcept {
  const TimeNs wall_ns = t_ns + wall_offset_ns;
  // Integer division truncates towards zero; before 1970 that would round up.
  return wall_ns / 1000 - (wall_ns % 1000 < 0 ? 1 : 0);
}

std::int8_t toLcm(TrackingState state) noexcept {
  switch (state) {
    case TrackingState::kTracking: return pose_t::TRACKING;
    case TrackingState::kPredicting: return pose_t::PREDICTING;
    case TrackingState::kLost: break;
  }
  return pose_t::LOST;
}

std::int8_t toLcm(Handedness handedness) noexcept {
  return handedness == Handedness::kLeft ? pose_t::LEFT : pose_t::RIGHT;
}

void toPose(const TrackStep& step, const FrameMetadata& frame, const GloveModel& glove,
            pose_t& out) noexcept {
  startPose(step, toUtime(poseTime(step, frame), frame.wall_offset_ns), frame, glove, out);
  if (step.filter.state == TrackingState::kLost) return;
  fillPose(step.filter, step.filter.pose, step.filter.tip, step.filter.markers, out);
  demoteIfNonFinite(out);
}

void toPredictedPose(const TrackStep& step, const FrameMetadata& frame, const GloveModel& glove,
                     pose_t& out) noexcept {
  const TimeNs horizon_ns = step.filter.predicted_t - step.filter.t;
  startPose(step, toUtime(poseTime(step, frame) + horizon_ns, frame.wall_offset_ns), frame, glove,
            out);
  if (step.filter.state == TrackingState::kLost) return;
  fillPose(step.filter, step.filter.predicted_pose, step.filter.predicted_tip,
           markerPositions(glove, step.filter.predicted_pose), out);
  client::growCovariance(out, static_cast<double>(horizon_ns) * 1e-9);
  demoteIfNonFinite(out);
}

bool toGrabEvent(const TrackStep& step, const FrameMetadata& frame, const GloveModel& glove,
                 grab_event_t& out) noexcept {
  const GrabEvent& event = step.grab.event;
  if (event.type == GrabEventType::kNone) return false;
  out.utime = toUtime(event.t_ns, frame.wall_offset_ns);
  out.sequence = frame.sequence;
  out.glove_id = glove.glove_id;
  out.type = event.type == GrabEventType::kGrab ? grab_event_t::GRAB : grab_event_t::RELEASE;
  const bool finite = event.tip_position.allFinite();
  for (int i = 0; i < 3; ++i) out.tip_position[i] = finite ? event.tip_position[i] : 0.0;
  return true;
}

static_assert(static_cast<int>(CameraState::kStreaming) == status_t::CAMERA_STREAMING &&
              static_cast<int>(CameraState::kStalled) == status_t::CAMERA_STALLED &&
              static_cast<int>(CameraState::kLost) == status_t::CAMERA_LOST);

void toStatus(const TrackerStatus& status, status_t& out) {
  out.utime = toUtime(status.t_ns, status.wall_offset_ns);
  out.source = status.source;
  out.uptime_s = finiteOrZero(status.uptime_s);
  const size_t cameras = status.cameras.size();
  out.camera_count = static_cast<std::int32_t>(cameras);
  out.frames_received.resize(cameras);
  out.frames_dropped.resize(cameras);
  out.incomplete.resize(cameras);
  out.missing_packets.resize(cameras);
  out.camera_state.resize(cameras);
  out.last_frame_age_ms.resize(cameras);
  out.camera_reconnects.resize(cameras);
  out.sequence_slips.resize(cameras);
  out.time_jumps.resize(cameras);
  for (size_t i = 0; i < cameras; ++i) {
    const CameraHealth health = i < status.camera_health.size() ? status.camera_health[i] : CameraHealth{};
    out.camera_state[i] = static_cast<std::int8_t>(health.state);
    out.last_frame_age_ms[i] = 1e-6 * static_cast<double>(health.last_frame_age_ns);
    out.camera_reconnects[i] = health.reconnects;
    out.sequence_slips[i] = health.sequence_slips;
    out.time_jumps[i] = health.time_jumps;
    const CameraStats& camera = status.cameras[i];
    out.frames_received[i] = camera.frames;
    out.frames_dropped[i] = camera.dropped;
    out.incomplete[i] = camera.incomplete;
    out.missing_packets[i] = camera.missing_packets;
  }
  out.pairs_made = status.pairs_made;
  out.pairs_unpaired = status.pairs_unpaired;
  out.desync = status.desync;
  out.skew_us = status.skew_ns / 1000;
  out.sets_held_back = status.sets_held_back;
  out.tracking_state = toLcm(status.tracking_state);
  out.processing_p50_us = finiteOrZero(status.processing_p50_us);
  out.processing_p99_us = finiteOrZero(status.processing_p99_us);
  out.latency_p50_us = finiteOrZero(status.latency_p50_us);
  out.latency_p99_us = finiteOrZero(status.latency_p99_us);
  out.messages_dropped = status.messages_dropped;
  for (size_t i = 0; i < 3; ++i) {
    out.link_length_residual_mm[i] = finiteOrZero(status.link_length_residual_mm[i]);
  }
  out.calibration_ok = status.calibration_ok;
  out.filter_resets_rejections = status.filter.resets_rejections;
  out.filter_resets_timeout = status.filter.resets_timeout;
  out.filter_resets_numerical = status.filter.resets_numerical;
}

void toBlobs(const FrameMetadata& frame, std::span<const std::vector<Blob>> blobs_per_camera,
             std::span<const std::int64_t> sequence_per_camera, blobs_t& out) noexcept {
  out.utime = toUtime(frame.t_ns, frame.wall_offset_ns);
  out.t_ns = frame.t_ns;
  out.sequence = frame.sequence;
  out.camera_count = static_cast<std::int32_t>(blobs_per_camera.size());
  out.cameras.resize(blobs_per_camera.size());
  for (size_t c = 0; c < blobs_per_camera.size(); ++c) {
    const std::vector<Blob>& blobs = blobs_per_camera[c];
    camera_blobs_t& camera = out.cameras[c];
    camera.sequence = c < sequence_per_camera.size() ? sequence_per_camera[c] : frame.sequence;
    camera.blob_count = static_cast<std::int32_t>(blobs.size());
    camera.blobs.resize(blobs.size());
    for (size_t b = 0; b < blobs.size(); ++b) {
      const Blob& blob = blobs[b];
      blob_t& m = camera.blobs[b];
      m.centroid_u_px = blob.centroid_px.x();
      m.centroid_v_px = blob.centroid_px.y();
      m.weight = blob.weight;
      m.area_px = blob.area_px;
      m.peak = blob.peak;
      m.saturated_px = blob.saturated_px;
      m.min_x = blob.min_x;
      m.min_y = blob.min_y;
      m.max_x = blob.max_x;
      m.max_y = blob.max_y;
      m.major_axis_px = blob.major_axis_px;
      m.minor_axis_px = blob.minor_axis_px;
    }
  }
}

void fromBlobs(const blobs_t& message, std::vector<std::vector<Blob>>& blobs_per_camera) {
  blobs_per_camera.resize(message.cameras.size());
  for (size_t c = 0; c < message.cameras.size(); ++c) {
    const camera_blobs_t& camera = message.cameras[c];
    std::vector<Blob>& blobs = blobs_per_camera[c];
    blobs.resize(camera.blobs.size());
    for (size_t b = 0; b < camera.blobs.size(); ++b) {
      const blob_t& m = camera.blobs[b];
      Blob& blob = blobs[b];
      blob.centroid_px = Vec2(m.centroid_u_px, m.centroid_v_px);
      blob.weight = m.weight;
      blob.area_px = m.area_px;
      blob.peak = m.peak;
      blob.saturated_px = m.saturated_px;
      blob.min_x = m.min_x;
      blob.min_y = m.min_y;
      blob.max_x = m.max_x;
      blob.max_y = m.max_y;
      blob.major_axis_px = m.major_axis_px;
      blob.minor_axis_px = m.minor_axis_px;
    }
  }
}

void toDebugImage(const ImageView& image, CameraIndex camera, int downsample,
                  std::span<const Blob> blobs, const FrameMetadata& frame,
                  debug_image_t& out) noexcept {
  const int factor = std::max(1, downsample);
  const int width = image.empty() ? 0 : image.width_px / factor;
  const int height = image.empty() ? 0 : image.height_px / factor;
  out.utime = toUtime(frame.t_ns, frame.wall_offset_ns);
  out.sequence = frame.sequence;
  out.camera = camera;
  out.width = width;
  out.height = height;
  out.downsample = factor;
  out.data_size = width * height;
  out.data.resize(static_cast<size_t>(out.data_size));
  const int block = factor * factor;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      int sum = 0;
      for (int dy = 0; dy < factor; ++dy) {
        const std::uint8_t* row = image.row(y * factor + dy) + x * factor;
        for (int dx = 0; dx < factor; ++dx) sum += row[dx];
      }
      out.data[static_cast<size_t>(y * width + x)] = static_cast<std::uint8_t>(sum / block);
    }
  }
  out.blob_count = static_cast<std::int32_t>(blobs.size());
  out.blob_u_px.resize(blobs.size());
  out.blob_v_px.resize(blobs.size());
  for (size_t b = 0; b < blobs.size(); ++b) {
    out.blob_u_px[b] = static_cast<float>(blobs[b].centroid_px.x());
    out.blob_v_px[b] = static_cast<float>(blobs[b].centroid_px.y());
  }
}

}  // namespace fingertrack
