#include "fingertrack/calibration/ball_capture.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/stereo/epipolar.hpp"

namespace fingertrack::calibration {

Violations BallLayout::validate() const {
  Checks c;
  c.inRange("balls", balls, 2, kMaxBalls);
  c.require(!distances.empty(), "distances", "0", "at least one known distance is needed");
  for (size_t i = 0; i < distances.size(); ++i) {
    const KnownDistance& d = distances[i];
    const std::string key = "distances[" + std::to_string(i) + "]";
    c.require(d.ball_a >= 0 && d.ball_a < balls && d.ball_b >= 0 && d.ball_b < balls && d.ball_a != d.ball_b,
              key, std::to_string(d.ball_a) + "-" + std::to_string(d.ball_b), "must join two different balls of the layout");
    c.require(std::isfinite(d.length_m) && d.length_m > 0, key + ".length_m", formatValue(d.length_m), "must be positive");
  }
  return c.take();
}

Violations IdentificationOptions::validate() const {
  Checks c;
  c.positive("max_reprojection_px", max_reprojection_px).positive("max_length_mismatch", max_length_mismatch);
  return c.take();
}

BallLayout gloveLayout(const GloveModel& glove) {
  BallLayout layout{"glove", kMarkerCount, {}};
  for (int link = 0; link < 3; ++link) layout.distances.push_back({link, link + 1, glove.link_lengths[static_cast<size_t>(link)]});
  return layout;
}

BallLayout wandLayout(double length_m) { return {"wand", 2, {{0, 1, length_m}}}; }

namespace {

/// RMS relative misfit of the known distances when layout ball k is point order[k], at the best
/// common scale (so that the rig's unit does not matter).
double lengthMismatch(const BallLayout& layout, const std::array<Vec3, kMaxBalls>& points,
                      const std::array<int, kMaxBalls>& order) {
  double dl = 0, dd = 0;
  std::array<double, 8> measured{};
  for (size_t k = 0; k < layout.distances.size() && k < measured.size(); ++k) {
    const KnownDistance& d = layout.distances[k];
    measured[k] = (points[static_cast<size_t>(order[static_cast<size_t>(d.ball_a)])] -
                   points[static_cast<size_t>(order[static_cast<size_t>(d.ball_b)])]).norm();
    dl += measured[k] * d.length_m;
    dd += measured[k] * measured[k];
  }
  if (!(dd > 0)) return std::numeric_limits<double>::infinity();
  const double scale = dl / dd;
  double sum = 0;
  for (size_t k = 0; k < layout.distances.size() && k < measured.size(); ++k) {
    const double relative = (scale * measured[k] - layout.distances[k].length_m) / layout.distances[k].length_m;
    sum += relative * relative;
  }
  return std::sqrt(sum / static_cast<double>(layout.distances.size()));
}

/// Which blobs carry each known distance (as unordered pairs): orders with the same key are the
/// same identification for the purpose of the distances (a wand's two ends).
std::vector<std::pair<int, int>> distanceKey(const BallLayout& layout, const std::array<int, kMaxBalls>& order) {
  std::vector<std::pair<int, int>> key;
  for (const KnownDistance& d : layout.distances) {
    const int a = order[static_cast<size_t>(d.ball_a)], b = order[static_cast<size_t>(d.ball_b)];
    key.emplace_back(std::min(a, b), std::max(a, b));
  }
  return key;
}

}  // namespace

std::vector<IdentifiedFrame> identifyBalls(const Rig& rig, const BallCapture& capture,
                                           const IdentificationOptions& options, IdentificationCounts* counts) {
  const BallLayout& layout = capture.layout;
  const int n = layout.balls;
  const size_t un = static_cast<size_t>(n);
  IdentificationCounts local;
  std::vector<IdentifiedFrame> identified;
  std::array<std::vector<ImagePoint>, 2> points;
  std::array<std::array<double, kMaxBalls>, kMaxBalls> rms{};
  std::array<std::array<Vec3, kMaxBalls>, kMaxBalls> pair_point{};
  for (size_t f = 0; f < capture.frames.size(); ++f) {
    const BlobFrame& frame = capture.frames[f];
    ++local.frames;
    if (frame.blobs[0].size() != un || frame.blobs[1].size() != un) {
      ++local.wrong_blob_count;
      continue;
    }
    for (CameraIndex c = 0; c < 2; ++c)
      undistortPoints(rig.camera(c).model, frame.blobs[static_cast<size_t>(c)], points[static_cast<size_t>(c)]);
    for (size_t a = 0; a < un; ++a)
      for (size_t b = 0; b < un; ++b) {
        const std::array<TriangulationInput, 2> observations{TriangulationInput{0, points[0][a]},
                                                             TriangulationInput{1, points[1][b]}};
        double pair_rms = 0;
        const auto p = triangulate(rig, observations, &pair_rms);
        rms[a][b] = p ? pair_rms : std::numeric_limits<double>::infinity();
        if (p) pair_point[a][b] = *p;
      }
    // Pairing across the cameras: exactly one permutation may fit, else the frame is ambiguous
    // (two balls on one epipolar line).
    std::array<int, kMaxBalls> pairing{}, fitting_pairing{};
    std::iota(pairing.begin(), pairing.begin() + n, 0);
    int fitting = 0;
    do {
      bool fits = true;
      for (size_t a = 0; a < un && fits; ++a) fits = rms[a][static_cast<size_t>(pairing[a])] <= options.max_reprojection_px;
      if (fits && ++fitting == 1) fitting_pairing = pairing;
    } while (std::next_permutation(pairing.begin(), pairing.begin() + n));
    if (fitting == 0) {
      ++local.unpaired;
      continue;
    }
    if (fitting > 1) {
      ++local.ambiguous;
      continue;
    }
    std::array<Vec3, kMaxBalls> ball_points{};
    double max_rms = 0;
    for (size_t a = 0; a < un; ++a) {
      ball_points[a] = pair_point[a][static_cast<size_t>(fitting_pairing[a])];
      max_rms = std::max(max_rms, rms[a][static_cast<size_t>(fitting_pairing[a])]);
    }
    // Order along the layout: the best order by the distance ratios, clearly better than any
    // order that puts the known distances between other balls.
    std::array<int, kMaxBalls> order{}, best_order{};
    std::iota(order.begin(), order.begin() + n, 0);
    double best = std::numeric_limits<double>::infinity(), second = best;
    std::vector<std::pair<int, int>> best_key;
    do {
      const double mismatch = lengthMismatch(layout, ball_points, order);
      const auto key = distanceKey(layout, order);
      if (mismatch < best) {
        if (key != best_key) second = best;
        best = mismatch;
        best_order = order;
        best_key = key;
      } else if (key != best_key && mismatch < second) {
        second = mismatch;
      }
    } while (std::next_permutation(order.begin(), order.begin() + n));
    if (!(best <= options.max_length_mismatch)) {
      ++local.mismatched;
      continue;
    }
    if (second <= 2.0 * best + 0.01) {
      ++local.ambiguous;
      continue;
    }
    IdentifiedFrame out;
    out.frame = static_cast<int>(f);
    out.max_rms_px = max_rms;
    for (size_t k = 0; k < un; ++k) {
      const size_t a = static_cast<size_t>(best_order[k]);
      out.pixel[k] = {frame.blobs[0][a], frame.blobs[1][static_cast<size_t>(fitting_pairing[a])]};
      out.point_world[k] = ball_points[a];
    }
    identified.push_back(out);
  }
  local.identified = static_cast<int>(identified.size());
  if (counts) *counts = local;
  return identified;
}

void checkBallCapture(const BallCapture& capture, const std::string& source) {
  throwIfInvalid(source, capture.layout.validate(), capture.layout.name + " layout ");
  const std::string& name = capture.layout.name;
  if (capture.frames.empty()) throw InputError(source, name + " frames", "0", "the " + name + " capture holds no frames");
  for (size_t c = 0; c < 2; ++c) {
    const bool seen = std::any_of(capture.frames.begin(), capture.frames.end(),
                                  [&](const BlobFrame& frame) { return !frame.blobs[c].empty(); });
    if (!seen)
      throw InputError(source, name + " camera " + std::to_string(c), "no blobs",
                       "the camera sees no ball in the whole " + name +
                           " capture: check its cable, exposure and infrared light, and that the balls are in its view");
  }
}

}  // namespace fingertrack::calibration
