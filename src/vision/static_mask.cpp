#include "fingertrack/vision/static_mask.hpp"

#include <algorithm>
#include <cmath>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/core/yaml_file.hpp"

namespace fingertrack {
namespace {

constexpr int kMaxCirclesPerCamera = 100'000;

std::string cameraKey(CameraIndex camera) { return "camera" + std::to_string(camera); }

void checkCameraCount(const std::string& source, int camera_count) {
  if (camera_count < 1 || camera_count > StaticMask::kMaxCameras) {
    throw InputError(source, "camera_count", std::to_string(camera_count),
                     "must be in [1, " + std::to_string(StaticMask::kMaxCameras) + "]");
  }
}

}  // namespace

StaticMask::StaticMask(int camera_count) {
  checkCameraCount("StaticMask", camera_count);
  circles_.resize(static_cast<size_t>(camera_count));
}

const std::vector<MaskCircle>& StaticMask::circles(CameraIndex camera) const noexcept {
  static const std::vector<MaskCircle> kNone;
  if (camera < 0 || camera >= cameraCount()) return kNone;
  return circles_[static_cast<size_t>(camera)];
}

void StaticMask::add(CameraIndex camera, const MaskCircle& circle) {
  if (camera < 0 || camera >= cameraCount()) {
    throw InputError("StaticMask", "camera", std::to_string(camera),
                     "must be in [0, " + std::to_string(cameraCount() - 1) + "]");
  }
  if (!(circle.radius_px > 0.0) || !std::isfinite(circle.radius_px) ||
      !circle.centre_px.allFinite()) {
    throw InputError("StaticMask", cameraKey(camera) + ".radius_px", formatValue(circle.radius_px),
                     "must be a finite number > 0 with a finite centre");
  }
  circles_[static_cast<size_t>(camera)].push_back(circle);
}

std::size_t StaticMask::size() const noexcept {
  std::size_t total = 0;
  for (const auto& list : circles_) total += list.size();
  return total;
}

bool StaticMask::masked(CameraIndex camera, const Vec2& point_px) const noexcept {
  for (const MaskCircle& circle : circles(camera)) {
    if ((point_px - circle.centre_px).squaredNorm() <= circle.radius_px * circle.radius_px) {
      return true;
    }
  }
  return false;
}

void StaticMask::removeMasked(CameraIndex camera, std::vector<Blob>& blobs) const noexcept {
  if (circles(camera).empty()) return;
  blobs.erase(std::remove_if(blobs.begin(), blobs.end(),
                             [&](const Blob& blob) { return masked(camera, blob.centroid_px); }),
              blobs.end());
}

StaticMask loadStaticMask(const std::string& path) {
  const YamlMap file = YamlMap::openFile(path);
  const int camera_count = file.integer("camera_count");
  if (camera_count < 1 || camera_count > StaticMask::kMaxCameras) {
    file.fail("camera_count", std::to_string(camera_count),
              "must be in [1, " + std::to_string(StaticMask::kMaxCameras) + "]");
  }
  StaticMask mask(camera_count);
  for (CameraIndex c = 0; c < camera_count; ++c) {
    const YamlMap camera = file.map(cameraKey(c));
    const int count = camera.integer("circles");
    if (count < 0 || count > kMaxCirclesPerCamera) {
      camera.fail("circles", std::to_string(count),
                  "must be in [0, " + std::to_string(kMaxCirclesPerCamera) + "]");
    }
    if (count == 0) continue;
    const Eigen::MatrixXd rows = camera.matrix("circles_px", count, 3);
    for (int r = 0; r < count; ++r) {
      if (!(rows(r, 2) > 0.0)) {
        camera.fail("circles_px[" + std::to_string(r) + ",2]", formatValue(rows(r, 2)),
                    "radius must be > 0 px");
      }
      mask.add(c, MaskCircle{Vec2(rows(r, 0), rows(r, 1)), rows(r, 2)});
    }
  }
  file.rejectUnknownKeys();
  return mask;
}

void saveStaticMask(const std::string& path, const StaticMask& mask) {
  checkCameraCount(path, mask.cameraCount());
  YamlWriter out(path);
  out.comment("fingertrack static mask: blobs whose centroid lies within radius of a centre");
  out.comment("are ignored. circles_px rows: centre u, centre v, radius (pixels, distorted).");
  out.integer("camera_count", mask.cameraCount());
  for (CameraIndex c = 0; c < mask.cameraCount(); ++c) {
    const std::vector<MaskCircle>& circles = mask.circles(c);
    out.beginMap(cameraKey(c));
    out.integer("circles", static_cast<int>(circles.size()));
    if (!circles.empty()) {
      Eigen::MatrixXd rows(static_cast<Eigen::Index>(circles.size()), 3);
      for (size_t i = 0; i < circles.size(); ++i) {
        const auto r = static_cast<Eigen::Index>(i);
        rows.row(r) << circles[i].centre_px.x(), circles[i].centre_px.y(), circles[i].radius_px;
      }
      out.matrix("circles_px", rows);
    }
    out.endMap();
  }
  out.close();
}

Violations StaticMaskOptions::validate() const {
  Checks checks;
  checks.positive("radius_px", radius_px);
  checks.require(std::isfinite(min_presence_pct) && min_presence_pct > 0.0 &&
                     min_presence_pct <= 100.0,
                 "min_presence_pct", formatValue(min_presence_pct), "must be in (0, 100]");
  checks.positive("window_s", window_s);
  checks.atLeast("min_frames", min_frames, 1);
  checks.nonNegative("margin_px", margin_px);
  checks.atLeast("max_candidates", max_candidates, 1);
  return checks.take();
}

StaticMaskLearner::StaticMaskLearner(int camera_count, StaticMaskOptions options)
    : options_(options) {
  throwIfInvalid("StaticMaskOptions", options_.validate());
  checkCameraCount("StaticMaskLearner", camera_count);
  cameras_.resize(static_cast<size_t>(camera_count));
  for (CameraState& camera : cameras_) {
    camera.candidates.reserve(static_cast<size_t>(options_.max_candidates));
    camera.touched.reserve(static_cast<size_t>(options_.max_candidates));
  }
}

void StaticMaskLearner::reset() noexcept {
  for (CameraState& camera : cameras_) {
    camera.candidates.clear();
    camera.touched.clear();
    camera.frames = 0;
    camera.first_t_ns = 0;
    camera.done = false;
  }
}

void StaticMaskLearner::addFrame(CameraIndex camera_index, TimeNs t_ns,
                                 const std::vector<Blob>& blobs) noexcept {
  if (camera_index < 0 || camera_index >= static_cast<int>(cameras_.size())) return;
  CameraState& camera = cameras_[static_cast<size_t>(camera_index)];
  const auto window_ns = static_cast<TimeNs>(std::llround(options_.window_s * 1e9));
  if (camera.done) return;
  if (camera.frames == 0) camera.first_t_ns = t_ns;
  // The first frame past the window ends learning (and is not used).
  if (camera.frames >= options_.min_frames && t_ns - camera.first_t_ns >= window_ns) {
    camera.done = true;
    return;
  }
  const int frame = camera.frames++;

  // Each candidate takes the nearest of this frame's blobs within the radius; blobs that are
  // nobody's nearest-in-reach start candidates of their own.
  const double reach2 = options_.radius_px * options_.radius_px;
  camera.touched.clear();
  for (const Blob& blob : blobs) {
    const Vec2& p = blob.centroid_px;
    int nearest = -1;
    double nearest2 = reach2;
    for (size_t i = 0; i < camera.candidates.size(); ++i) {
      const double d2 = (p - camera.candidates[i].mean_px).squaredNorm();
      if (d2 <= nearest2) {
        nearest2 = d2;
        nearest = static_cast<int>(i);
      }
    }
    if (nearest >= 0) {
      Candidate& candidate = camera.candidates[static_cast<size_t>(nearest)];
      if (candidate.last_frame != frame) {
        candidate.last_frame = frame;
        candidate.pending_px = p;
        candidate.pending2 = nearest2;
        camera.touched.push_back(nearest);
      } else if (nearest2 < candidate.pending2) {
        candidate.pending_px = p;
        candidate.pending2 = nearest2;
      }
    } else if (camera.candidates.size() < camera.candidates.capacity()) {
      Candidate fresh;
      fresh.mean_px = p;
      fresh.hits = 1;
      fresh.last_frame = frame;
      fresh.pending2 = 0.0;
      fresh.min_px = fresh.max_px = p;
      camera.candidates.push_back(fresh);
    }
  }
  for (int index : camera.touched) {
    Candidate& candidate = camera.candidates[static_cast<size_t>(index)];
    ++candidate.hits;
    candidate.mean_px += (candidate.pending_px - candidate.mean_px) / candidate.hits;
    candidate.min_px = candidate.min_px.cwiseMin(candidate.pending_px);
    candidate.max_px = candidate.max_px.cwiseMax(candidate.pending_px);
  }
}

bool StaticMaskLearner::complete() const noexcept {
  return std::all_of(cameras_.begin(), cameras_.end(),
                     [](const CameraState& camera) { return camera.done; });
}

StaticMask StaticMaskLearner::result() const {
  StaticMask mask(static_cast<int>(cameras_.size()));
  for (size_t c = 0; c < cameras_.size(); ++c) {
    const CameraState& camera = cameras_[c];
    if (camera.frames == 0) continue;
    const double needed = options_.min_presence_pct / 100.0 * camera.frames;
    for (const Candidate& candidate : camera.candidates) {
      if (candidate.hits < needed) continue;
      // The farthest corner of the centroids' bounding box bounds the farthest centroid.
      const Vec2 reach = (candidate.max_px - candidate.mean_px)
                             .cwiseMax(candidate.mean_px - candidate.min_px);
      mask.add(static_cast<CameraIndex>(c),
               MaskCircle{candidate.mean_px, reach.norm() + options_.margin_px});
    }
  }
  return mask;
}

}  // namespace fingertrack
