#include "fingertrack/viewer/view.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/imgproc.hpp>

namespace fingertrack::viewer {

namespace {

// Overlays are drawn without anti-aliasing: their pixels keep their exact colours, which is
// what a user looks for and what the tests find.
constexpr std::size_t kKeptFrames = 512;
// Images are large (80 kB each at 320 × 256): only the last few sets wait for their partners.
constexpr std::size_t kKeptImageSets = 8;
constexpr int kBlobRingPx = 5;
constexpr int kChainRingPx = 8;
const cv::Size kDefaultPanel(320, 256);

cv::Point toCvPoint(const cv::Point2d& p) { return {cvRound(p.x), cvRound(p.y)}; }

template <class Map>
void keepNewest(Map& map, std::size_t count = kKeptFrames) {
  while (map.size() > count) map.erase(map.begin());
}

const char* stateName(std::int8_t state) {
  switch (state) {
    case pose_t::TRACKING: return "TRACKING";
    case pose_t::PREDICTING: return "PREDICTING";
    default: return "LOST";
  }
}

/// Camera pixel the magnifier centres on: the pose's markers when the chain is drawn, else the
/// blobs, else the image centre.
Vec2 gloveCentre(const ViewerState& state, std::int64_t sequence, const pose_t* pose, const Rig* rig, CameraIndex camera,
                 bool calibrated) {
  Vec2 sum(0.0, 0.0);
  int count = 0;
  if (calibrated && pose != nullptr && pose->sequence == sequence && pose->tracking_state != pose_t::LOST) {
    for (int m = 0; m < kMarkerCount; ++m)
      if (const auto pixel = rig->project(camera, Vec3(pose->markers[m][0], pose->markers[m][1], pose->markers[m][2]))) {
        sum += *pixel;
        ++count;
      }
  }
  if (count == 0)
    for (const Vec2& blob : state.blobCentroids(sequence, camera)) {
      sum += blob;
      ++count;
    }
  if (count > 0) return sum / count;
  const std::vector<const debug_image_t*> images = state.images(sequence);
  const debug_image_t& image = *images[static_cast<std::size_t>(camera)];
  return {0.5 * image.width * image.downsample, 0.5 * image.height * image.downsample};
}

/// The panel's region around `centre_px` (camera pixels), drawn `zoom` times larger in the
/// magnifier row under it, overlays included.
void magnify(cv::Mat& view, const PanelLayout& panel, const Vec2& centre_px, int row_y, int row_height, int zoom) {
  const cv::Size source(std::min(panel.size.width, panel.size.width / zoom),
                        std::min(panel.size.height, row_height / zoom));
  const cv::Point2d centre = panel.toView(centre_px);
  const int x = std::clamp(cvRound(centre.x) - source.width / 2, panel.origin.x,
                           panel.origin.x + panel.size.width - source.width);
  const int y = std::clamp(cvRound(centre.y) - source.height / 2, panel.origin.y,
                           panel.origin.y + panel.size.height - source.height);
  cv::Mat magnified;
  cv::resize(view(cv::Rect(x, y, source.width, source.height)), magnified,
             cv::Size(source.width * zoom, source.height * zoom), 0, 0, cv::INTER_NEAREST);
  magnified.copyTo(view(cv::Rect(panel.origin.x, row_y, magnified.cols, magnified.rows)));
}

}  // namespace

cv::Point2d PanelLayout::toView(const Vec2& camera_px) const {
  const double scale = static_cast<double>(zoom) / downsample;
  return {origin.x + (camera_px.x() + 0.5) * scale - 0.5, origin.y + (camera_px.y() + 0.5) * scale - 0.5};
}

Vec2 PanelLayout::toCamera(const cv::Point2d& view_px) const {
  const double scale = static_cast<double>(zoom) / downsample;
  return {(view_px.x - origin.x + 0.5) / scale - 0.5, (view_px.y - origin.y + 0.5) / scale - 0.5};
}

bool PanelLayout::contains(const cv::Point2d& view_px) const {
  return view_px.x >= origin.x && view_px.y >= origin.y && view_px.x < origin.x + size.width &&
         view_px.y < origin.y + size.height;
}

std::vector<Vec2> epipolarCurve(const Rig& rig, CameraIndex camera_a, const Vec2& pixel_a, CameraIndex camera_b,
                                double min_depth, double max_depth, int samples) {
  std::vector<Vec2> curve;
  const RigCamera& a = rig.camera(camera_a);
  const CameraModel& b = rig.camera(camera_b).model;
  const Vec3 ray = a.model.bearing(pixel_a);
  for (int i = 0; i < samples; ++i) {
    const double depth = min_depth * std::pow(max_depth / min_depth, static_cast<double>(i) / (samples - 1));
    const Vec3 p_world = a.T_world_cam * (ray * (depth / ray.z()));
    const std::optional<Vec2> pixel = rig.project(camera_b, p_world);
    if (!pixel) continue;
    const bool near_image = pixel->x() > -b.width() && pixel->x() < 2.0 * b.width() && pixel->y() > -b.height() &&
                            pixel->y() < 2.0 * b.height();
    if (near_image) curve.push_back(*pixel);
  }
  return curve;
}

void drawBlob(cv::Mat& view, const cv::Point2d& centre, bool selected) {
  const cv::Scalar& colour = selected ? kSelectedBlobColour : kBlobColour;
  cv::circle(view, toCvPoint(centre), kBlobRingPx, colour, 1, cv::LINE_8);
  cv::circle(view, toCvPoint(centre), 2, colour, cv::FILLED);
}

void drawEpipolarCurve(cv::Mat& view, const PanelLayout& panel, const std::vector<Vec2>& curve_px) {
  if (curve_px.size() < 2) return;
  std::vector<cv::Point> points;
  for (const Vec2& p : curve_px) points.push_back(toCvPoint(panel.toView(p)));
  cv::Mat roi = view(cv::Rect(panel.origin, panel.size));
  for (cv::Point& p : points) p -= panel.origin;
  cv::polylines(roi, points, false, kEpipolarColour, 1, cv::LINE_8);
}

void drawChain(cv::Mat& view, const PanelLayout& panel, const Rig& rig, CameraIndex camera, const pose_t& pose) {
  if (pose.tracking_state == pose_t::LOST) return;
  cv::Mat roi = view(cv::Rect(panel.origin, panel.size));
  const cv::Point2d offset(panel.origin.x, panel.origin.y);
  std::vector<std::optional<cv::Point2d>> balls;
  for (int m = 0; m < kMarkerCount; ++m) {
    const auto& marker = pose.markers[m];
    const std::optional<Vec2> pixel = rig.project(camera, Vec3(marker[0], marker[1], marker[2]));
    balls.push_back(pixel ? std::optional(panel.toView(*pixel) - offset) : std::nullopt);
  }
  for (int m = 0; m + 1 < kMarkerCount; ++m)
    if (balls[static_cast<std::size_t>(m)] && balls[static_cast<std::size_t>(m) + 1])
      cv::line(roi, toCvPoint(*balls[static_cast<std::size_t>(m)]), toCvPoint(*balls[static_cast<std::size_t>(m) + 1]),
               kChainColour, 1, cv::LINE_8);
  for (int m = 0; m < kMarkerCount; ++m) {
    const auto& ball = balls[static_cast<std::size_t>(m)];
    if (!ball) continue;
    cv::circle(roi, toCvPoint(*ball), kChainRingPx, kChainColour, 1, cv::LINE_8);
    const std::string label = "p" + std::to_string(m);
    cv::putText(roi, label, toCvPoint(*ball + cv::Point2d(kChainRingPx + 2, -kChainRingPx - 2)),
                cv::FONT_HERSHEY_SIMPLEX, 0.4, kChainColour, 1, cv::LINE_AA);
  }
  const std::optional<Vec2> tip =
      rig.project(camera, Vec3(pose.tip_position[0], pose.tip_position[1], pose.tip_position[2]));
  if (tip) cv::drawMarker(roi, toCvPoint(panel.toView(*tip) - offset), kTipColour, cv::MARKER_CROSS, 10, 1);
}

void ViewerState::addDebugImage(const debug_image_t& image) {
  if (image.camera < 0 || image.camera >= camera_count_) return;
  auto& set = images_[image.sequence];
  const bool was_complete = completeSet(set);
  if (set.size() < static_cast<std::size_t>(camera_count_)) set.resize(static_cast<std::size_t>(camera_count_));
  set[static_cast<std::size_t>(image.camera)] = image;
  if (!was_complete && completeSet(set)) ++complete_sets_;
  keepNewest(images_, kKeptImageSets);
}

bool ViewerState::completeSet(const std::vector<std::optional<debug_image_t>>& set) const {
  if (camera_count_ == 0 || set.size() < static_cast<std::size_t>(camera_count_)) return false;
  return std::all_of(set.begin(), set.end(), [](const auto& image) { return image.has_value(); });
}

void ViewerState::addPose(const pose_t& pose, TimeNs received_ns, std::int64_t received_utime) {
  poses_[pose.sequence] = pose;
  keepNewest(poses_);
  newest_pose_ = pose;
  pose_receipts_.push_back(received_ns);
  while (pose_receipts_.size() > 4096) pose_receipts_.pop_front();
  pose_age_ms_ = 1e-3 * static_cast<double>(received_utime - pose.utime);
}

void ViewerState::addGrab(const grab_event_t& event) { last_grab_ = event; }

void ViewerState::addStatus(const status_t& status) { status_ = status; }

void ViewerState::addBlobs(const blobs_t& blobs) {
  blobs_[blobs.sequence] = blobs;
  keepNewest(blobs_);
}

std::optional<std::int64_t> ViewerState::completeImageSequence() const {
  for (auto it = images_.rbegin(); it != images_.rend(); ++it)
    if (completeSet(it->second)) return it->first;
  return std::nullopt;
}

std::vector<const debug_image_t*> ViewerState::images(std::int64_t sequence) const {
  std::vector<const debug_image_t*> out;
  const auto it = images_.find(sequence);
  if (it == images_.end()) return out;
  for (const auto& image : it->second) out.push_back(image ? &*image : nullptr);
  return out;
}

const pose_t* ViewerState::pose(std::optional<std::int64_t> sequence) const {
  if (sequence)
    if (const auto it = poses_.find(*sequence); it != poses_.end()) return &it->second;
  return newest_pose_ ? &*newest_pose_ : nullptr;
}

const blobs_t* ViewerState::blobs(std::int64_t sequence) const {
  const auto it = blobs_.find(sequence);
  return it == blobs_.end() ? nullptr : &it->second;
}

std::vector<Vec2> ViewerState::blobCentroids(std::int64_t sequence, CameraIndex camera) const {
  std::vector<Vec2> centroids;
  if (const blobs_t* recorded = blobs(sequence); recorded && camera < recorded->camera_count) {
    for (const blob_t& blob : recorded->cameras[static_cast<std::size_t>(camera)].blobs)
      centroids.emplace_back(blob.centroid_u_px, blob.centroid_v_px);
    return centroids;
  }
  const std::vector<const debug_image_t*> set = images(sequence);
  if (camera < 0 || static_cast<std::size_t>(camera) >= set.size() || set[static_cast<std::size_t>(camera)] == nullptr)
    return centroids;
  const debug_image_t& image = *set[static_cast<std::size_t>(camera)];
  for (int i = 0; i < image.blob_count; ++i)
    centroids.emplace_back(image.blob_u_px[static_cast<std::size_t>(i)], image.blob_v_px[static_cast<std::size_t>(i)]);
  return centroids;
}

double ViewerState::poseRateHz(TimeNs now_ns) const {
  const auto recent = std::count_if(pose_receipts_.begin(), pose_receipts_.end(),
                                    [&](TimeNs t) { return t > now_ns - 1'000'000'000 && t <= now_ns; });
  return static_cast<double>(recent);
}

Violations ViewOptions::validate() const {
  Checks c;
  c.inRange("zoom", zoom, 1, 16)
      .inRange("gap_px", gap_px, 0, 200)
      .inRange("magnifier_zoom", magnifier_zoom, 0, 16)
      .inRange("magnifier_height_px", magnifier_height_px, 40, 1000)
      .inRange("text_height_px", text_height_px, 40, 400);
  return c.take();
}

std::vector<PanelLayout> panelLayouts(const ViewerState& state, const ViewOptions& options) {
  std::vector<PanelLayout> panels;
  const std::optional<std::int64_t> sequence = state.completeImageSequence();
  const std::vector<const debug_image_t*> images = sequence ? state.images(*sequence) : std::vector<const debug_image_t*>{};
  const std::size_t count = std::max<std::size_t>(images.size(), 2);
  int x = 0;
  for (std::size_t c = 0; c < count; ++c) {
    PanelLayout panel;
    const debug_image_t* image = c < images.size() ? images[c] : nullptr;
    panel.downsample = image ? std::max(1, image->downsample) : 1;
    panel.zoom = options.zoom;
    panel.size = image ? cv::Size(image->width * options.zoom, image->height * options.zoom) : kDefaultPanel;
    panel.origin = {x, 0};
    x += panel.size.width + options.gap_px;
    panels.push_back(panel);
  }
  return panels;
}

cv::Mat composeView(const ViewerState& state, const Rig* rig, const Selection& selection, TimeNs now_ns,
                    const ViewOptions& options) {
  const std::vector<PanelLayout> panels = panelLayouts(state, options);
  int width = 0, height = 0;
  for (const PanelLayout& panel : panels) {
    width = std::max(width, panel.origin.x + panel.size.width);
    height = std::max(height, panel.size.height);
  }
  const int magnifier_px = options.magnifierRowPx();
  cv::Mat view(height + magnifier_px + options.text_height_px, std::max(width, 640), CV_8UC3, cv::Scalar(32, 32, 32));
  const std::optional<std::int64_t> sequence = state.completeImageSequence();
  const pose_t* pose = state.pose(sequence);
  const auto cameras = static_cast<CameraIndex>(panels.size());
  const bool calibrated = rig != nullptr && rig->cameraCount() == cameras;
  if (sequence) {
    const std::vector<const debug_image_t*> images = state.images(*sequence);
    for (CameraIndex c = 0; c < cameras; ++c) {
      const debug_image_t& image = *images[static_cast<std::size_t>(c)];
      const PanelLayout& panel = panels[static_cast<std::size_t>(c)];
      if (image.width <= 0 || image.height <= 0 || image.data_size != image.width * image.height) continue;
      const cv::Mat grey(image.height, image.width, CV_8UC1, const_cast<std::uint8_t*>(image.data.data()));
      cv::Mat zoomed, bgr;
      cv::resize(grey, zoomed, panel.size, 0, 0, cv::INTER_NEAREST);
      cv::cvtColor(zoomed, bgr, cv::COLOR_GRAY2BGR);
      bgr.copyTo(view(cv::Rect(panel.origin, panel.size)));
    }
    const std::vector<Vec2> selected_blobs = state.blobCentroids(*sequence, selection.camera);
    const bool have_selection = selection.camera >= 0 && selection.camera < cameras && selection.blob >= 0 &&
                                selection.blob < static_cast<int>(selected_blobs.size());
    if (calibrated && have_selection)
      for (CameraIndex c = 0; c < cameras; ++c)
        if (c != selection.camera)
          drawEpipolarCurve(view, panels[static_cast<std::size_t>(c)],
                            epipolarCurve(*rig, selection.camera,
                                          selected_blobs[static_cast<std::size_t>(selection.blob)], c));
    if (calibrated && pose != nullptr && pose->sequence == *sequence)
      for (CameraIndex c = 0; c < cameras; ++c) drawChain(view, panels[static_cast<std::size_t>(c)], *rig, c, *pose);
    for (CameraIndex c = 0; c < cameras; ++c) {
      const std::vector<Vec2> blobs = state.blobCentroids(*sequence, c);
      for (std::size_t i = 0; i < blobs.size(); ++i)
        drawBlob(view, panels[static_cast<std::size_t>(c)].toView(blobs[i]),
                 c == selection.camera && static_cast<int>(i) == selection.blob);
    }
  }

  if (magnifier_px > 0 && sequence)
    for (CameraIndex c = 0; c < cameras; ++c)
      magnify(view, panels[static_cast<std::size_t>(c)], gloveCentre(state, *sequence, pose, rig, c, calibrated),
              height, magnifier_px, options.magnifier_zoom);

  std::vector<std::string> lines;
  char line[256];
  if (pose != nullptr) {
    std::snprintf(line, sizeof line, "frame %lld  %s  tip %+.3f %+.3f %+.3f m  alpha %.0f deg  %s (%.2f)",
                  static_cast<long long>(pose->sequence), stateName(pose->tracking_state), pose->tip_position[0],
                  pose->tip_position[1], pose->tip_position[2], radToDeg(pose->alpha),
                  pose->grabbing ? "GRAB" : "open", pose->grab_strength);
  } else {
    std::snprintf(line, sizeof line, "no pose yet");
  }
  lines.emplace_back(line);
  const status_t* status = state.status();
  const std::optional<double> age = state.poseAgeMs();
  std::snprintf(line, sizeof line, "poses %.0f/s  latency p50 %.2f p99 %.2f ms (daemon)  age %s", state.poseRateHz(now_ns),
                status ? 1e-3 * status->latency_p50_us : 0.0, status ? 1e-3 * status->latency_p99_us : 0.0,
                age && std::abs(*age) < 10'000.0 ? (std::to_string(static_cast<int>(std::lround(*age))) + " ms").c_str()
                                                 : "n/a");
  lines.emplace_back(line);
  if (status != nullptr) {
    std::snprintf(line, sizeof line, "%s  sets %lld  unpaired %lld  dropped msgs %lld  calibration %s",
                  status->source.c_str(), static_cast<long long>(status->pairs_made),
                  static_cast<long long>(status->pairs_unpaired), static_cast<long long>(status->messages_dropped),
                  status->calibration_ok ? "ok" : "CHECK");
    lines.emplace_back(line);
  }
  if (const auto& event = state.lastGrabEvent()) {
    std::snprintf(line, sizeof line, "last %s at frame %lld  tip %+.3f %+.3f %+.3f m",
                  event->type == grab_event_t::GRAB ? "GRAB" : "RELEASE", static_cast<long long>(event->sequence),
                  event->tip_position[0], event->tip_position[1], event->tip_position[2]);
    lines.emplace_back(line);
  }
  if (!calibrated) lines.emplace_back("no calibration for these cameras (--calibration FILE): no chain, no epipolar curves");
  if (!sequence) lines.emplace_back("no debug images yet (daemon: lcm.debug_image_rate_hz > 0)");
  for (std::size_t i = 0; i < lines.size(); ++i)
    cv::putText(view, lines[i], {8, height + magnifier_px + 18 + static_cast<int>(i) * 18}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
                kTextColour, 1, cv::LINE_AA);
  return view;
}

}  // namespace fingertrack::viewer
