// The screenshot of the viewer end-to-end test (viewer_e2e_run.sh), against the replay's truth:
//   viewer_e2e_check SCREENSHOT REPLAY_DIR FRAME DOWNSAMPLE
// The true markers of FRAME, projected with the replay's calibration and mapped through the
// debug images' downsampling and the viewer's default zoom, must carry a blob marker (the blob
// colour at the centre) and the chain's ring and segments; no blob or chain colour may appear
// far from every marker; the epipolar curve drawn in camera 1 must be the curve of one of the
// markers of camera 0. Prints what it measured; exit 1 on any failure.
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/viewer/view.hpp"

namespace {

using namespace fingertrack;
using namespace fingertrack::viewer;

int failures = 0;
void check(bool ok, const std::string& what) {
  std::printf("%s: %s\n", ok ? "ok" : "FAILED", what.c_str());
  failures += ok ? 0 : 1;
}

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream stream(line);
  for (std::string field; std::getline(stream, field, ',');) fields.push_back(field);
  return fields;
}

/// The truth.csv row of one frame, by column name.
std::map<std::string, double> truthRow(const std::string& path, long frame) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> header = split(line);
  while (std::getline(in, line)) {
    const std::vector<std::string> fields = split(line);
    if (fields.empty() || std::stol(fields[0]) != frame) continue;
    std::map<std::string, double> row;
    for (std::size_t i = 0; i < header.size() && i < fields.size(); ++i) row[header[i]] = std::strtod(fields[i].c_str(), nullptr);
    return row;
  }
  return {};
}

bool is(const cv::Vec3b& pixel, const cv::Scalar& colour) {
  return pixel == cv::Vec3b(static_cast<std::uint8_t>(colour[0]), static_cast<std::uint8_t>(colour[1]),
                            static_cast<std::uint8_t>(colour[2]));
}

int countNear(const cv::Mat& view, const cv::Point2d& p, double r_min, double r_max, const cv::Scalar& colour) {
  int count = 0;
  const int r = static_cast<int>(std::ceil(r_max));
  for (int dy = -r; dy <= r; ++dy)
    for (int dx = -r; dx <= r; ++dx) {
      const cv::Point q(cvRound(p.x) + dx, cvRound(p.y) + dy);
      const double d = std::hypot(q.x - p.x, q.y - p.y);
      if (d < r_min || d > r_max || q.x < 0 || q.y < 0 || q.x >= view.cols || q.y >= view.rows) continue;
      count += is(view.at<cv::Vec3b>(q), colour) ? 1 : 0;
    }
  return count;
}

double distanceToCurve(const std::vector<cv::Point2d>& curve, const cv::Point2d& q) {
  double best = 1e300;
  for (std::size_t i = 0; i + 1 < curve.size(); ++i) {
    const cv::Point2d d = curve[i + 1] - curve[i];
    const double t = std::clamp((q - curve[i]).dot(d) / d.dot(d), 0.0, 1.0);
    best = std::min(best, std::hypot(curve[i].x + t * d.x - q.x, curve[i].y + t * d.y - q.y));
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: viewer_e2e_check SCREENSHOT REPLAY_DIR FRAME DOWNSAMPLE\n");
    return 2;
  }
  const cv::Mat view = cv::imread(argv[1], cv::IMREAD_COLOR);
  const std::string replay = argv[2];
  const long frame = std::strtol(argv[3], nullptr, 10);
  const int downsample = std::atoi(argv[4]);
  if (view.empty()) {
    std::printf("FAILED: cannot read %s\n", argv[1]);
    return 1;
  }
  const Rig rig = loadStereoCalibration(replay + "/calibration.yaml");
  const std::map<std::string, double> truth = truthRow(replay + "/truth.csv", frame);
  if (truth.empty()) {
    std::printf("FAILED: frame %ld is not in %s/truth.csv\n", frame, replay.c_str());
    return 1;
  }
  const ViewOptions options;  // the viewer ran with its defaults
  std::vector<PanelLayout> panels;
  int x = 0;
  for (CameraIndex c = 0; c < rig.cameraCount(); ++c) {
    const CameraModel& model = rig.camera(c).model;
    PanelLayout panel;
    panel.downsample = downsample;
    panel.zoom = options.zoom;
    panel.origin = {x, 0};
    panel.size = {model.width() / downsample * options.zoom, model.height() / downsample * options.zoom};
    x += panel.size.width + options.gap_px;
    panels.push_back(panel);
  }
  check(view.cols == std::max(640, x - options.gap_px) &&
            view.rows == panels[0].size.height + options.magnifierRowPx() + options.text_height_px,
        "screenshot is " + std::to_string(view.cols) + "x" + std::to_string(view.rows) +
            " as two panels, the magnifiers and text");
  if (failures > 0) return 1;  // the panels would not be where the rest of the checks look

  std::vector<std::vector<cv::Point2d>> truth_view(static_cast<std::size_t>(rig.cameraCount()));
  for (CameraIndex c = 0; c < rig.cameraCount(); ++c) {
    const PanelLayout& panel = panels[static_cast<std::size_t>(c)];
    for (int m = 0; m < kMarkerCount; ++m) {
      const std::string p = "p" + std::to_string(m);
      const Vec3 marker(truth.at(p + "_x"), truth.at(p + "_y"), truth.at(p + "_z"));
      const std::optional<Vec2> pixel = rig.project(c, marker);
      if (!pixel) continue;
      const cv::Point2d at = panel.toView(*pixel);
      truth_view[static_cast<std::size_t>(c)].push_back(at);
      const std::string name = "camera " + std::to_string(c) + " " + p;
      char where[64];
      std::snprintf(where, sizeof where, " at view (%.1f, %.1f)", at.x, at.y);
      if (truth.at("vis_c" + std::to_string(c) + "_" + p) < 0.5) {
        std::printf("skip: %s not visible in the truth\n", name.c_str());
        continue;
      }
      check(countNear(view, at, 0.0, 1.5, kBlobColour) + countNear(view, at, 0.0, 1.5, kSelectedBlobColour) > 0,
            name + where + ": blob marker");
      check(countNear(view, at, 7.0, 9.5, kChainColour) >= 8, name + where + ": chain ring");
    }
    const auto& balls = truth_view[static_cast<std::size_t>(c)];
    for (std::size_t m = 0; m + 1 < balls.size(); ++m) {
      const std::string name = "camera " + std::to_string(c) + " chain segment p" + std::to_string(m) + "-p" +
                               std::to_string(m + 1);
      // The blob rings (radius 5) are drawn over the chain: a shorter segment is all covered.
      const cv::Point2d d = balls[m + 1] - balls[m];
      if (std::hypot(d.x, d.y) < 14.0) {
        std::printf("skip: %s is %.1f view px long, under the blob rings\n", name.c_str(), std::hypot(d.x, d.y));
        continue;
      }
      check(countNear(view, 0.5 * (balls[m] + balls[m + 1]), 0.0, 1.5, kChainColour) > 0, name);
    }
    // Nothing blob- or chain-coloured away from the glove (the chess scenario has no clutter);
    // 40 px holds the rings and the labels.
    int stray = 0;
    for (int y = panel.origin.y; y < panel.origin.y + panel.size.height; ++y)
      for (int xx = panel.origin.x; xx < panel.origin.x + panel.size.width; ++xx) {
        const cv::Vec3b& pixel = view.at<cv::Vec3b>(y, xx);
        if (!is(pixel, kBlobColour) && !is(pixel, kChainColour)) continue;
        bool near = false;
        for (const cv::Point2d& b : balls) near = near || std::hypot(xx - b.x, y - b.y) < 40.0;
        stray += near ? 0 : 1;
      }
    check(stray == 0, "camera " + std::to_string(c) + ": " + std::to_string(stray) + " overlay pixels away from the glove");
  }

  // The viewer's default selection is blob 0 of camera 0: its curve in camera 1 must be the
  // epipolar curve of one of camera 0's true markers.
  std::vector<cv::Point> yellow;
  const PanelLayout& right = panels[1];
  for (int y = right.origin.y; y < right.origin.y + right.size.height; ++y)
    for (int xx = right.origin.x; xx < right.origin.x + right.size.width; ++xx)
      if (is(view.at<cv::Vec3b>(y, xx), kEpipolarColour)) yellow.emplace_back(xx, y);
  check(yellow.size() > 100, std::to_string(yellow.size()) + " epipolar curve pixels in camera 1");
  double best_fraction = 0.0;
  for (int m = 0; m < kMarkerCount; ++m) {
    const std::string p = "p" + std::to_string(m);
    const std::optional<Vec2> in_0 =
        rig.project(0, Vec3(truth.at(p + "_x"), truth.at(p + "_y"), truth.at(p + "_z")));
    if (!in_0) continue;
    std::vector<cv::Point2d> curve;
    for (const Vec2& q : epipolarCurve(rig, 0, *in_0, 1)) curve.push_back(right.toView(q));
    int on = 0;
    for (const cv::Point& q : yellow) on += distanceToCurve(curve, q) < 1.5 ? 1 : 0;
    const double fraction = yellow.empty() ? 0.0 : static_cast<double>(on) / static_cast<double>(yellow.size());
    std::printf("epipolar curve of camera 0's %s: %.1f %% of the drawn pixels within 1.5 px\n", p.c_str(), 100 * fraction);
    best_fraction = std::max(best_fraction, fraction);
  }
  check(best_fraction > 0.95, "the drawn curve is the epipolar curve of a true marker");
  return failures == 0 ? 0 : 1;
}
