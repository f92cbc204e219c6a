#pragma once
// Static reflections (a watch on the table, a screw head, a lamp) are blobs that stay where they
// are while the glove moves. The learner watches the blobs of frames in which no glove is tracked
// (at start, or on request) and keeps the positions seen in most of them; the resulting mask
// removes blobs there before matching. The mask is saved and drawn by the viewer.
//
// The rule: per camera, blobs are grouped into candidates by position (a blob joins the nearest
// candidate within radius_px, at most one blob per candidate and frame, the nearest). A candidate
// present in at least min_presence_pct of the camera's learning frames is a static reflection;
// its circle is centred on the mean centroid and reaches the farthest centroid seen plus
// margin_px. A marker that rests for part of the window, or passes by, falls short of the share;
// one that passes within a circle after learning is masked there, and only there.
#include <string>
#include <vector>

#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"
#include "fingertrack/vision/segmentation.hpp"

namespace fingertrack {

struct MaskCircle {
  Vec2 centre_px{0, 0};
  double radius_px = 0.0;
};

/// Per camera, the circles whose blobs are ignored.
class StaticMask {
 public:
  static constexpr int kMaxCameras = 16;

  StaticMask() = default;
  /// camera_count in [1, kMaxCameras]; throws InputError("StaticMask", …) otherwise.
  explicit StaticMask(int camera_count);

  int cameraCount() const noexcept { return static_cast<int>(circles_.size()); }
  /// Empty for a camera index the mask does not know.
  const std::vector<MaskCircle>& circles(CameraIndex camera) const noexcept;
  /// Throws InputError("StaticMask", …) for an unknown camera or a radius that is not > 0.
  void add(CameraIndex camera, const MaskCircle& circle);
  std::size_t size() const noexcept;

  /// True when the point lies within (inclusive) one of the camera's circles.
  bool masked(CameraIndex camera, const Vec2& point_px) const noexcept;
  /// Removes the blobs whose centroid is masked, keeping the order of the others. In place: no
  /// allocation, no exceptions.
  void removeMasked(CameraIndex camera, std::vector<Blob>& blobs) const noexcept;

 private:
  std::vector<std::vector<MaskCircle>> circles_;
};

/// YAML (OpenCV FileStorage): camera_count, then per camera a map camera<i> with `circles` (the
/// count) and, when it is > 0, `circles_px`, a circles × 3 matrix of centre u, centre v, radius.
/// Unknown keys and bad values raise InputError naming the file, the key and the value.
StaticMask loadStaticMask(const std::string& path);
void saveStaticMask(const std::string& path, const StaticMask& mask);

struct StaticMaskOptions {
  /// A blob within this distance of a candidate's centre is the same reflection again.
  double radius_px = 2.0;
  /// A candidate seen in at least this share of a camera's learning frames is static.
  double min_presence_pct = 90.0;
  /// A camera's learning ends with its first frame this long after its first one.
  double window_s = 1.0;
  /// ...and at least this many frames per camera, so a high share means something.
  int min_frames = 10;
  /// Added to the spread of a reflection's centroids to make its mask radius, for the centroid
  /// noise of a blob that the learning frames did not show.
  double margin_px = 1.5;
  /// Candidates tracked per camera; glints beyond this are not followed (fixed memory).
  int max_candidates = 4096;

  Violations validate() const;
};

/// Learns a StaticMask from the blobs of frames without a glove. Memory is reserved at
/// construction; addFrame() does not allocate and does not throw.
class StaticMaskLearner {
 public:
  /// Throws InputError("StaticMaskOptions", …) for invalid options or camera_count.
  StaticMaskLearner(int camera_count, StaticMaskOptions options = {});

  /// Feeds the blobs of one frame of `camera` in which no glove is tracked. Frames from the end
  /// of that camera's window on (or of an unknown camera) are ignored.
  void addFrame(CameraIndex camera, TimeNs t_ns, const std::vector<Blob>& blobs) noexcept;
  /// Every camera has seen a frame past its window, and at least min_frames before it.
  bool complete() const noexcept;
  /// The static reflections learnt so far (before complete() too).
  StaticMask result() const;
  /// Forgets everything and starts a new window with the next frame ("on request").
  void reset() noexcept;

 private:
  struct Candidate {
    Vec2 mean_px{0, 0};
    int hits = 0;
    /// Frame number of the last hit, so that two blobs of one frame count once.
    int last_frame = -1;
    /// This frame's nearest blob so far and its squared distance.
    Vec2 pending_px{0, 0};
    double pending2 = 0.0;
    /// Bounding box of the centroids counted.
    Vec2 min_px{0, 0}, max_px{0, 0};
  };
  struct CameraState {
    std::vector<Candidate> candidates;
    /// Candidates hit in the current frame (reserved; cleared per frame).
    std::vector<int> touched;
    int frames = 0;
    TimeNs first_t_ns = 0;
    bool done = false;
  };

  StaticMaskOptions options_;
  std::vector<CameraState> cameras_;
};

}  // namespace fingertrack
