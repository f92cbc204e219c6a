#pragma once
// Captures of several balls at known distances from each other: the glove (four balls, the
// three link lengths between consecutive ones) or a two-ball wand. Their known distances enter
// the self-calibration's bundle adjustment, where they determine the focal lengths that one
// waved marker leaves free on converging rigs, and the metric scale (docs/calibration.md).
//
// A frame holds each camera's blobs unordered, as segmentation finds them; identifyBalls() pairs
// them across the cameras and orders them along the layout, dropping frames it cannot identify
// beyond doubt.
#include <array>
#include <span>
#include <string>
#include <vector>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/model/glove.hpp"

namespace fingertrack::calibration {

inline constexpr int kMaxBalls = 4;

/// Raw (distorted) blob centroids of one frame, per camera, in no particular order.
struct BlobFrame {
  TimeNs t_ns = 0;
  std::array<std::vector<Vec2>, 2> blobs;
};

/// |X_ball_a − X_ball_b| = length_m.
struct KnownDistance {
  int ball_a = 0;
  int ball_b = 1;
  double length_m = 0.0;
};

struct BallLayout {
  /// Names the capture in messages and reports ("glove", "wand").
  std::string name;
  int balls = 2;
  std::vector<KnownDistance> distances;

  Violations validate() const;
};

/// The glove's balls p0..p3 with its three link lengths between consecutive balls.
BallLayout gloveLayout(const GloveModel& glove);
/// A wand: two balls `length_m` apart.
BallLayout wandLayout(double length_m);

struct BallCapture {
  BallLayout layout;
  std::vector<BlobFrame> frames;
};

/// A frame whose blobs were identified: ball k (layout order) at pixel[k] in cameras 0 and 1.
struct IdentifiedFrame {
  /// Index into the capture's frames.
  int frame = 0;
  std::array<std::array<Vec2, 2>, kMaxBalls> pixel{};
  /// Triangulated ball centres in the rig's world frame and units (camera 0 for the rig of a
  /// self-calibration in progress).
  std::array<Vec3, kMaxBalls> point_world{};
  /// Largest reprojection RMS of one ball.
  double max_rms_px = 0.0;
};

struct IdentificationOptions {
  /// A pairing of blobs across the cameras is possible when its reprojection RMS is at most this.
  double max_reprojection_px = 1.0;
  /// Largest RMS of (s · d − L) / L over the known distances for the best scale s: loose while
  /// the focal lengths are still unknown (they distort the reconstruction by several per cent).
  double max_length_mismatch = 0.25;

  Violations validate() const;
};

struct IdentificationCounts {
  int frames = 0;
  /// Frames with another number of blobs than balls in a camera.
  int wrong_blob_count = 0;
  /// Frames where no pairing across the cameras fits within max_reprojection_px.
  int unpaired = 0;
  /// Frames with more than one fitting pairing, or two orders fitting the known distances.
  int ambiguous = 0;
  /// Frames whose distances do not fit the layout (a stray reflection, a misidentified ball).
  int mismatched = 0;
  int identified = 0;
};

/// Identifies the balls of every frame with the rig's epipolar geometry and the layout's
/// distance ratios (the rig's scale does not matter). Never throws for bad frames: they are
/// counted.
std::vector<IdentifiedFrame> identifyBalls(const Rig& rig, const BallCapture& capture,
                                           const IdentificationOptions& options,
                                           IdentificationCounts* counts = nullptr);

/// Throws InputError(source, ...) when the capture cannot be used at all: an invalid layout, no
/// frames, or a camera that never sees a ball.
void checkBallCapture(const BallCapture& capture, const std::string& source);

}  // namespace fingertrack::calibration
