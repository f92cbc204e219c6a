#include "fingertrack/calibration/capture.hpp"

#include <algorithm>
#include <cstdio>

#include "fingertrack/capture/frame_pool.hpp"
#include "fingertrack/capture/stereo_pairer.hpp"
#include "fingertrack/core/input_error.hpp"

namespace fingertrack::calibration {

Violations WaveCaptureOptions::validate() const {
  Checks checks;
  checks.atLeast("target_samples", target_samples, 1).inRange("max_seconds", max_seconds, 0.0, 1e6);
  Violations all = checks.take();
  appendPrefixed(all, segment.validate(), "segment.");
  appendPrefixed(all, mask.validate(), "mask.");
  return all;
}

WaveCapture::WaveCapture(int width_px, int height_px, WaveCaptureOptions options)
    : width_px_(width_px),
      height_px_(height_px),
      options_(std::move(options)),
      learner_(2, options_.mask),
      mask_(2),
      learning_(options_.learn_mask),
      blobs_(2) {
  throwIfInvalid("WaveCaptureOptions", options_.validate());
  if (width_px != 0 || height_px != 0) setSize(width_px, height_px);
  samples_.reserve(static_cast<std::size_t>(options_.target_samples));
  sample_blobs_.reserve(static_cast<std::size_t>(options_.target_samples));
  for (auto& blobs : blobs_) blobs.reserve(64);
}

void WaveCapture::setSize(int width_px, int height_px) {
  width_px_ = width_px;
  height_px_ = height_px;
  for (CoverageGrid& grid : coverage_) grid = CoverageGrid(width_px, height_px);
}

void WaveCapture::setMask(StaticMask mask) {
  mask_ = std::move(mask);
  learning_ = false;
}

bool WaveCapture::addImages(TimeNs t_ns, std::span<const ImageView> images) noexcept {
  if (images.size() != 2 || images[0].empty()) return false;
  if (width_px_ == 0) {
    // Once per capture, at its first frame set.
    try {
      setSize(images[0].width_px, images[0].height_px);
    } catch (...) {
      return false;
    }
  }
  for (std::size_t c = 0; c < 2; ++c) segment(images[c], options_.segment, scratch_[c], blobs_[c]);
  if (learning_) {
    for (CameraIndex c = 0; c < 2; ++c) learner_.addFrame(c, t_ns, blobs_[static_cast<std::size_t>(c)]);
    if (learner_.complete()) {
      // Setup work, once per capture: the mask's few circles.
      try {
        mask_ = learner_.result();
      } catch (...) {
        mask_ = StaticMask(2);
      }
      learning_ = false;
    }
  }
  for (CameraIndex c = 0; c < 2; ++c) {
    auto& blobs = blobs_[static_cast<std::size_t>(c)];
    const std::size_t before = blobs.size();
    mask_.removeMasked(c, blobs);
    counts_.masked_blobs += static_cast<std::int64_t>(before - blobs.size());
  }
  return sample(t_ns);
}

bool WaveCapture::addBlobs(TimeNs t_ns, std::span<const std::vector<Blob>> blobs) noexcept {
  if (blobs.size() != 2) return false;
  for (std::size_t c = 0; c < 2; ++c) blobs_[c].assign(blobs[c].begin(), blobs[c].end());
  learning_ = false;
  return sample(t_ns);
}

bool WaveCapture::sample(TimeNs t_ns) noexcept {
  if (!started_) first_t_ns_ = t_ns;
  started_ = true;
  last_t_ns_ = std::max(last_t_ns_, t_ns);
  ++counts_.sets;
  if (learning_) {
    ++counts_.learning;
    return false;
  }
  if (blobs_[0].empty() || blobs_[1].empty()) {
    ++counts_.no_blob;
    return false;
  }
  if (blobs_[0].size() > 1 || blobs_[1].size() > 1) {
    ++counts_.several_blobs;
    return false;
  }
  PointSample kept;
  kept.t_ns = t_ns;
  SampleBlobs sizes;
  for (std::size_t c = 0; c < 2; ++c) {
    kept.pixel[c] = blobs_[c][0].centroid_px;
    sizes.major_axis_px[c] = blobs_[c][0].major_axis_px;
    sizes.area_px[c] = blobs_[c][0].area_px;
    coverage_[c].add(kept.pixel[c]);
  }
  samples_.push_back(kept);
  sample_blobs_.push_back(sizes);
  ++counts_.kept;
  return true;
}

bool WaveCapture::targetReached() const noexcept {
  return static_cast<std::int64_t>(samples_.size()) >= options_.target_samples;
}

double WaveCapture::elapsedSeconds() const noexcept {
  return started_ ? 1e-9 * static_cast<double>(last_t_ns_ - first_t_ns_) : 0.0;
}

bool WaveCapture::timeUp() const noexcept {
  return options_.max_seconds > 0.0 && elapsedSeconds() >= options_.max_seconds;
}

bool WaveCapture::done() const noexcept { return targetReached() || timeUp(); }

const char* toString(CaptureEnd end) {
  switch (end) {
    case CaptureEnd::kTarget: return "target reached";
    case CaptureEnd::kTimeUp: return "time limit reached";
    case CaptureEnd::kStopped: return "stopped";
    case CaptureEnd::kEndOfData: return "end of data";
    case CaptureEnd::kDeviceLost: return "camera lost";
  }
  return "?";
}

CaptureEnd runCapture(FrameSource& source, WaveCapture& capture, const std::atomic<bool>& stop,
                      const std::function<void(const WaveCapture&, TimeNs, std::span<const std::int64_t>)>& on_set,
                      TimeNs grab_timeout_ns) {
  if (source.cameraCount() != 2)
    throw InputError("--source", "cameras", std::to_string(source.cameraCount()),
                     "the calibration needs exactly two cameras");
  const int cameras = source.cameraCount();
  FramePool pool(cameras * (StereoPairerOptions{}.pending_per_camera + 2) + cameras);
  StereoPairerOptions pairing;
  pairing.camera_count = cameras;
  StereoPairer pairer(pool, pairing);
  FrameSet set;
  std::array<ImageView, 2> views{};
  std::array<std::int64_t, 2> sequences{};
  CaptureEnd end = CaptureEnd::kStopped;
  while (true) {
    if (stop.load()) {
      end = CaptureEnd::kStopped;
      break;
    }
    if (capture.targetReached()) {
      end = CaptureEnd::kTarget;
      break;
    }
    if (capture.timeUp()) {
      end = CaptureEnd::kTimeUp;
      break;
    }
    bool finished = false;
    for (CameraIndex c = 0; c < cameras && !finished; ++c) {
      CameraFrame* frame = pool.acquire();
      if (frame == nullptr) break;
      const GrabStatus status = source.camera(c).grab(*frame, grab_timeout_ns);
      if (status != GrabStatus::kFrame) {
        pool.release(frame);
        if (status == GrabStatus::kEndOfData || status == GrabStatus::kDeviceLost) {
          end = status == GrabStatus::kEndOfData ? CaptureEnd::kEndOfData : CaptureEnd::kDeviceLost;
          finished = true;
        }
        continue;
      }
      if (!pairer.push(frame, set)) continue;
      for (std::size_t k = 0; k < 2; ++k) {
        views[k] = set.frames[k]->image.view();
        sequences[k] = set.frames[k]->sequence;
      }
      capture.addImages(set.t_ns, views);
      pool.release(set);
      if (on_set) on_set(capture, set.t_ns, sequences);
    }
    if (finished) break;
  }
  pairer.flush();
  return end;
}

std::string progressText(const WaveCapture& capture, int bar_width) {
  const CaptureCounts& n = capture.counts();
  const int target = capture.options().target_samples;
  const double share = std::min(1.0, static_cast<double>(n.kept) / target);
  const auto filled = static_cast<int>(share * bar_width);
  char line[256];
  std::snprintf(line, sizeof line, "[%s%s] %lld / %d samples  %.1f s\n",
                std::string(static_cast<std::size_t>(filled), '#').c_str(),
                std::string(static_cast<std::size_t>(bar_width - filled), '.').c_str(),
                static_cast<long long>(n.kept), target, capture.elapsedSeconds());
  std::string text = line;
  if (capture.learningMask()) {
    text += "learning static reflections: keep the marker out of view\n";
  } else {
    std::snprintf(line, sizeof line,
                  "frame sets %lld: skipped %lld without a blob in a camera, %lld with several; "
                  "%lld blobs masked (%zu static reflections)\n",
                  static_cast<long long>(n.sets), static_cast<long long>(n.no_blob),
                  static_cast<long long>(n.several_blobs), static_cast<long long>(n.masked_blobs),
                  capture.mask().size());
    text += line;
  }
  const std::array<CoverageGrid, 2> grids{capture.coverage(0), capture.coverage(1)};
  std::array<std::string, 2> titles;
  for (CameraIndex c = 0; c < 2; ++c) {
    std::snprintf(line, sizeof line, "camera %d: %.0f %%", c, 100.0 * grids[static_cast<std::size_t>(c)].coveredFraction());
    titles[static_cast<std::size_t>(c)] = line;
  }
  return text + sideBySide(grids, titles);
}

}  // namespace fingertrack::calibration
