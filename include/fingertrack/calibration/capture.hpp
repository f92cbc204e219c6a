#pragma once
// Live wand capture for the self-calibration (docs/calibration.md, "Capture"): frame sets from
// any FrameSource, paired by the daemon's StereoPairer, segmented with the daemon's settings,
// static reflections learnt and masked first (StaticMaskLearner, as fingertrackd does), and a
// sample kept only where exactly one blob is left in each camera. Everything else is counted.
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "fingertrack/calibration/coverage.hpp"
#include "fingertrack/calibration/points_file.hpp"
#include "fingertrack/capture/frame_source.hpp"
#include "fingertrack/core/image.hpp"
#include "fingertrack/core/validation.hpp"
#include "fingertrack/vision/segmentation.hpp"
#include "fingertrack/vision/static_mask.hpp"

namespace fingertrack::calibration {

struct WaveCaptureOptions {
  SegmentOptions segment;
  /// Learn static reflections over the first mask.window_s of frames (keep the marker out of
  /// view meanwhile) and mask them from then on; false keeps every blob.
  bool learn_mask = true;
  StaticMaskOptions mask;
  /// Stop once this many samples are kept…
  int target_samples = 3000;
  /// …or this long after the first frame set, on the frames' clock (host time for live
  /// sources, the source's own clock offline); 0 = no limit.
  double max_seconds = 0.0;

  Violations validate() const;
};

struct CaptureCounts {
  std::int64_t sets = 0;
  /// Sets spent learning the static mask (not sampled).
  std::int64_t learning = 0;
  std::int64_t kept = 0;
  /// Skipped: a camera with no blob, or (no camera empty) a camera with more than one.
  std::int64_t no_blob = 0;
  std::int64_t several_blobs = 0;
  /// Blobs removed by the static mask.
  std::int64_t masked_blobs = 0;
};

/// One kept sample's blob sizes, for the report's focus check.
struct SampleBlobs {
  std::array<double, 2> major_axis_px{0.0, 0.0};
  std::array<int, 2> area_px{0, 0};
};

class WaveCapture {
 public:
  /// Two cameras of width × height pixels; 0 × 0 takes the size of the first images (a live
  /// source tells it only with its first frame). Throws InputError for invalid options.
  WaveCapture(int width_px, int height_px, WaveCaptureOptions options = {});

  /// Masks these static reflections from now on (a short capture after a long one keeps its
  /// mask instead of learning again with the marker in view).
  void setMask(StaticMask mask);

  /// Segments one frame set, masks, and keeps it as a sample when exactly one blob is left per
  /// camera. True when kept. No exceptions; no allocation until target_samples are exceeded.
  bool addImages(TimeNs t_ns, std::span<const ImageView> images) noexcept;
  /// The same for blobs segmented elsewhere (a blobs: log, already masked when recorded).
  bool addBlobs(TimeNs t_ns, std::span<const std::vector<Blob>> blobs) noexcept;

  /// Target reached or time up.
  bool done() const noexcept;
  bool targetReached() const noexcept;
  bool timeUp() const noexcept;
  bool learningMask() const noexcept { return learning_; }
  /// Seconds since the first set, on the frames' clock.
  double elapsedSeconds() const noexcept;

  const std::vector<PointSample>& samples() const noexcept { return samples_; }
  const std::vector<SampleBlobs>& sampleBlobs() const noexcept { return sample_blobs_; }
  const CaptureCounts& counts() const noexcept { return counts_; }
  const CoverageGrid& coverage(CameraIndex camera) const { return coverage_.at(static_cast<std::size_t>(camera)); }
  /// The last set's blobs per camera after masking (what a blobs: log records).
  const std::vector<std::vector<Blob>>& lastBlobs() const noexcept { return blobs_; }
  /// The static mask in use (empty while learning or with learn_mask false).
  const StaticMask& mask() const noexcept { return mask_; }
  const WaveCaptureOptions& options() const noexcept { return options_; }
  int widthPx() const noexcept { return width_px_; }
  int heightPx() const noexcept { return height_px_; }

 private:
  bool sample(TimeNs t_ns) noexcept;
  void setSize(int width_px, int height_px);

  int width_px_, height_px_;
  WaveCaptureOptions options_;
  StaticMaskLearner learner_;
  StaticMask mask_;
  bool learning_;
  std::array<SegmentScratch, 2> scratch_;
  std::vector<std::vector<Blob>> blobs_;
  std::vector<PointSample> samples_;
  std::vector<SampleBlobs> sample_blobs_;
  std::array<CoverageGrid, 2> coverage_;
  CaptureCounts counts_;
  bool started_ = false;
  TimeNs first_t_ns_ = 0;
  TimeNs last_t_ns_ = 0;
};

enum class CaptureEnd {
  kTarget,
  kTimeUp,
  /// The caller's stop flag (Enter, a signal).
  kStopped,
  kEndOfData,
  kDeviceLost,
};
const char* toString(CaptureEnd end);

/// Reads frame sets from a started two-camera source, camera by camera on this thread, pairs
/// them with a StereoPairer (the daemon's pairing), feeds them to `capture` and calls `on_set`
/// after each set (for a blobs: log and the progress display) until the capture is done, `stop`
/// is set, or the source ends. Live sources queue frames in their drivers meanwhile.
CaptureEnd runCapture(FrameSource& source, WaveCapture& capture, const std::atomic<bool>& stop,
                      const std::function<void(const WaveCapture&, TimeNs t_ns,
                                               std::span<const std::int64_t> sequences)>& on_set,
                      TimeNs grab_timeout_ns = 100'000'000);

/// The terminal progress for people: a bar towards the target, counts, and both coverage grids.
std::string progressText(const WaveCapture& capture, int bar_width = 40);

}  // namespace fingertrack::calibration
