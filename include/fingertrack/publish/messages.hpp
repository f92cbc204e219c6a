#pragma once
// Tracker output → LCM messages (docs/lcm.md). The only place where the run's clock becomes
// LCM's utime:
//   utime = floor((t_ns + wall_offset_ns) / 1000)   (µs since the Unix epoch, rounded down)
// No message ever carries NaN or infinity: a pose with any non-finite field is published as
// LOST with all pose fields zero (quaternions identity), a non-finite scalar elsewhere becomes 0.
//
// The per-frame conversions (pose, predicted pose, grab event, blobs, debug image) run on the
// tracking path: no exceptions, and no allocation once the message's arrays have grown to the
// scene. Status conversion runs about once a second and may allocate.
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "fingertrack/blobs_t.hpp"
#include "fingertrack/capture/frame_source.hpp"
#include "fingertrack/core/image.hpp"
#include "fingertrack/debug_image_t.hpp"
#include "fingertrack/filter/finger_filter.hpp"
#include "fingertrack/grab_event_t.hpp"
#include "fingertrack/model/glove.hpp"
#include "fingertrack/pipeline/tracker.hpp"
#include "fingertrack/pose_t.hpp"
#include "fingertrack/status_t.hpp"
#include "fingertrack/vision/segmentation.hpp"

namespace fingertrack {

inline constexpr const char* kPoseChannel = "FINGERTRACK_POSE";
inline constexpr const char* kPredictedPoseChannel = "FINGERTRACK_POSE_PREDICTED";
inline constexpr const char* kGrabChannel = "FINGERTRACK_GRAB";
inline constexpr const char* kStatusChannel = "FINGERTRACK_STATUS";
inline constexpr const char* kDebugImageChannel = "FINGERTRACK_DEBUG_IMAGE";
inline constexpr const char* kBlobsChannel = "FINGERTRACK_BLOBS";

/// What a frame set adds to its TrackStep to make messages.
struct FrameMetadata {
  /// Mid-exposure, on the run's clock (the time given to Tracker::process).
  TimeNs t_ns = 0;
  /// FrameSource::wallOffsetNs().
  TimeNs wall_offset_ns = 0;
  /// The source's frame number of camera 0.
  std::int64_t sequence = 0;
};

/// floor((t_ns + wall_offset_ns) / 1000).
std::int64_t toUtime(TimeNs t_ns, TimeNs wall_offset_ns) noexcept;

std::int8_t toLcm(TrackingState state) noexcept;
std::int8_t toLcm(Handedness handedness) noexcept;

/// The filter's pose of this frame set. Its utime is the filter's time (the frame's, unless the
/// frame arrived out of order and the filter kept its previous pose); LOST: the frame's time.
void toPose(const TrackStep& step, const FrameMetadata& frame, const GloveModel& glove,
            pose_t& out) noexcept;

/// The pose the process model predicts for step.filter.predicted_t (utime is that time). Markers
/// follow from the predicted joint angles; velocities are the current ones; the covariances are
/// the current ones grown over the horizon as client::extrapolatePose grows them.
void toPredictedPose(const TrackStep& step, const FrameMetadata& frame, const GloveModel& glove,
                     pose_t& out) noexcept;

/// False (out untouched) when the step fired no grab event.
bool toGrabEvent(const TrackStep& step, const FrameMetadata& frame, const GloveModel& glove,
                 grab_event_t& out) noexcept;

/// status_t.camera_state.
enum class CameraState : std::int8_t { kStreaming = 0, kStalled = 1, kLost = 2 };

/// Whether and how well a camera delivers, as the daemon and the pairer see it.
struct CameraHealth {
  CameraState state = CameraState::kStreaming;
  /// Run's clock: the status time minus the camera's last frame (or the run's start).
  TimeNs last_frame_age_ns = 0;
  /// Cumulative: reopened after it went away; sequence slips and time jumps (PairingStatus).
  std::int64_t reconnects = 0;
  std::int64_t sequence_slips = 0;
  std::int64_t time_jumps = 0;
};

/// Everything FINGERTRACK_STATUS reports, gathered by the daemon.
struct TrackerStatus {
  /// When the status was assembled, on the run's clock, and the source's wall offset.
  TimeNs t_ns = 0;
  TimeNs wall_offset_ns = 0;
  std::string source;
  double uptime_s = 0.0;
  std::vector<CameraStats> cameras;
  /// Parallel to cameras; missing entries are reported as streaming with age 0.
  std::vector<CameraHealth> camera_health;
  std::int64_t pairs_made = 0;
  std::int64_t pairs_unpaired = 0;
  bool desync = false;
  TimeNs skew_ns = 0;
  std::int64_t sets_held_back = 0;
  TrackingState tracking_state = TrackingState::kLost;
  double processing_p50_us = 0.0;
  double processing_p99_us = 0.0;
  double latency_p50_us = 0.0;
  double latency_p99_us = 0.0;
  std::int64_t messages_dropped = 0;
  std::array<double, 3> link_length_residual_mm{0.0, 0.0, 0.0};
  bool calibration_ok = true;
  FilterCounters filter;
};

void toStatus(const TrackerStatus& status, status_t& out);

/// The blobs of one frame set, camera by camera in rig order, each with its frame number.
void toBlobs(const FrameMetadata& frame, std::span<const std::vector<Blob>> blobs_per_camera,
             std::span<const std::int64_t> sequence_per_camera, blobs_t& out) noexcept;
/// The inverse for a replay: exactly the Blob values that were recorded.
void fromBlobs(const blobs_t& message, std::vector<std::vector<Blob>>& blobs_per_camera);

/// image shrunk by block means of downsample × downsample (a partial block at the right or bottom
/// edge is dropped), with the blob centroids in full-resolution pixels. downsample < 1 counts
/// as 1.
void toDebugImage(const ImageView& image, CameraIndex camera, int downsample,
                  std::span<const Blob> blobs, const FrameMetadata& frame,
                  debug_image_t& out) noexcept;

}  // namespace fingertrack
