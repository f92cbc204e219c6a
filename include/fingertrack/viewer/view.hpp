#pragma once
// fingertrack-view's picture (docs/viewer.md): both cameras' debug images side by side with the
// detected blobs, the epipolar curve of a selected blob in the other image, the identified chain
// p0..p3 (the pose's markers projected into each camera), the fingertip, and a text strip with
// tracking and grab state, fps and latency. ViewerState keeps the latest messages; composeView
// draws one frame of them. Nothing here opens a window.
#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "fingertrack/blobs_t.hpp"
#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/types.hpp"
#include "fingertrack/debug_image_t.hpp"
#include "fingertrack/grab_event_t.hpp"
#include "fingertrack/pose_t.hpp"
#include "fingertrack/status_t.hpp"

namespace fingertrack::viewer {

/// BGR colours of the overlays.
inline const cv::Scalar kBlobColour(0, 255, 0);
inline const cv::Scalar kSelectedBlobColour(255, 255, 0);
inline const cv::Scalar kEpipolarColour(0, 255, 255);
inline const cv::Scalar kChainColour(255, 0, 255);
inline const cv::Scalar kTipColour(0, 0, 255);
inline const cv::Scalar kTextColour(230, 230, 230);

/// Where one camera's image sits in the composed view. A debug-image pixel is the mean of a
/// downsample × downsample block of camera pixels and is drawn as zoom × zoom view pixels, so
/// with pixel-centre origins (docs/conventions.md) camera pixel u lands at
///   origin + (u + ½) · zoom / downsample − ½.
struct PanelLayout {
  int downsample = 1;
  int zoom = 1;
  cv::Point origin{0, 0};
  /// Of the panel in view pixels.
  cv::Size size{0, 0};

  cv::Point2d toView(const Vec2& camera_px) const;
  /// The inverse, for mouse clicks.
  Vec2 toCamera(const cv::Point2d& view_px) const;
  bool contains(const cv::Point2d& view_px) const;
};

/// The epipolar curve of `pixel_a` (camera a, distorted) in camera b: the ray of that pixel
/// sampled from min_depth to max_depth (along camera a's optical axis, log-spaced) and projected
/// into camera b with its distortion, so it is a curve, not a line. Only points in front of
/// camera b and within one image size of its image are kept.
std::vector<Vec2> epipolarCurve(const Rig& rig, CameraIndex camera_a, const Vec2& pixel_a, CameraIndex camera_b,
                                double min_depth = 0.1, double max_depth = 4.0, int samples = 200);

/// A blob: a ring and a filled centre dot in kBlobColour (kSelectedBlobColour when selected).
void drawBlob(cv::Mat& view, const cv::Point2d& centre, bool selected);
/// The curve (camera pixels of the panel's camera) as a polyline in kEpipolarColour.
void drawEpipolarCurve(cv::Mat& view, const PanelLayout& panel, const std::vector<Vec2>& curve_px);
/// The pose's markers projected into `camera`: the chain p0–p1–p2–p3 with a ring and a label at
/// each ball (kChainColour), and the fingertip as a cross (kTipColour). Nothing for a LOST pose.
void drawChain(cv::Mat& view, const PanelLayout& panel, const Rig& rig, CameraIndex camera, const pose_t& pose);

/// Which blob the epipolar curves belong to: blob `blob` of camera `camera`.
struct Selection {
  CameraIndex camera = 0;
  int blob = 0;
};

/// The latest messages, as a subscriber receives them: the last 8 debug image sets and the last
/// 512 poses and blob sets, by frame sequence. Time is the viewer's host clock.
class ViewerState {
 public:
  /// A set of debug images is complete when every one of `camera_count` cameras sent its image.
  explicit ViewerState(int camera_count = 2) : camera_count_(camera_count) {}

  void addDebugImage(const debug_image_t& image);
  void addPose(const pose_t& pose, TimeNs received_ns, std::int64_t received_utime);
  void addGrab(const grab_event_t& event);
  void addStatus(const status_t& status);
  void addBlobs(const blobs_t& blobs);

  /// The newest sequence for which every camera has a debug image.
  std::optional<std::int64_t> completeImageSequence() const;
  /// How many distinct complete image sets have arrived.
  int completeImageSets() const { return complete_sets_; }
  /// The images of that sequence, by camera (empty when there is none).
  std::vector<const debug_image_t*> images(std::int64_t sequence) const;
  /// The pose of that sequence if it is still held (the last 512 poses are), else the newest.
  const pose_t* pose(std::optional<std::int64_t> sequence) const;
  const blobs_t* blobs(std::int64_t sequence) const;
  /// The blob centroids of one camera's image of that sequence, full-resolution pixels: from
  /// FINGERTRACK_BLOBS when it carried that frame set (a played --record log), else the debug
  /// image's own list.
  std::vector<Vec2> blobCentroids(std::int64_t sequence, CameraIndex camera) const;
  const status_t* status() const { return status_ ? &*status_ : nullptr; }
  const std::optional<grab_event_t>& lastGrabEvent() const { return last_grab_; }
  /// Poses per second over the last second of receipts before `now_ns`.
  double poseRateHz(TimeNs now_ns) const;
  /// Receipt time minus utime of the newest pose, ms (meaningful when the daemon and the viewer
  /// share a wall clock, i.e. live; a replay's utime are the recording's).
  std::optional<double> poseAgeMs() const { return pose_age_ms_; }

 private:
  bool completeSet(const std::vector<std::optional<debug_image_t>>& set) const;

  std::map<std::int64_t, std::vector<std::optional<debug_image_t>>> images_;
  std::map<std::int64_t, pose_t> poses_;
  std::map<std::int64_t, blobs_t> blobs_;
  std::optional<pose_t> newest_pose_;
  std::optional<grab_event_t> last_grab_;
  std::optional<status_t> status_;
  std::deque<TimeNs> pose_receipts_;
  std::optional<double> pose_age_ms_;
  int camera_count_;
  int complete_sets_ = 0;
};

struct ViewOptions {
  /// View pixels per debug-image pixel.
  int zoom = 2;
  int gap_px = 8;
  /// Under each panel, its region around the glove magnified this many times (a glove a metre
  /// away spans a few dozen view pixels); 0 = no magnifier row.
  int magnifier_zoom = 3;
  int magnifier_height_px = 240;
  int text_height_px = 104;

  /// The magnifier row's height in view pixels (0 when it is off).
  int magnifierRowPx() const { return magnifier_zoom > 0 ? magnifier_height_px : 0; }

  Violations validate() const;
};

/// The composed picture of the newest complete image set and its pose: the panels, the
/// magnifier row, the text strip. Panels keep the size of
/// the last images (or 320 × 256) when there are none yet. `rig` (the calibration) is needed for
/// the epipolar curves and the chain; without it they are left out and the text says so.
cv::Mat composeView(const ViewerState& state, const Rig* rig, const Selection& selection, TimeNs now_ns,
                    const ViewOptions& options = {});

/// Where the panels of `state`'s newest complete image set are in composeView's picture.
std::vector<PanelLayout> panelLayouts(const ViewerState& state, const ViewOptions& options = {});

}  // namespace fingertrack::viewer
