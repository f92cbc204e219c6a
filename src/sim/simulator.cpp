#include "fingertrack/sim/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <opencv2/imgproc.hpp>

#include "background.hpp"
#include "blob_profile.hpp"
#include "fingertrack/core/input_error.hpp"
#include "random.hpp"

namespace fingertrack::sim {
namespace {

using detail::hashKey;
using detail::Random;

constexpr int kNormalTableSize = 1 << 16;
constexpr int kHaloTableSize = 1024;
/// Halo is cut at 3 sigma (value 1 %).
constexpr double kHaloExtentSigmas = 3.0;
/// Half the diagonal of a pixel: a pixel whose centre is farther than this from an edge does
/// not straddle it.
constexpr double kHalfPixelDiagonal = 0.7072;

std::uint8_t clampToByte(double v) {
  // Rounds half up; cheaper than lround on the per-pixel path.
  return static_cast<std::uint8_t>(std::clamp(v + 0.5, 0.0, 255.0));
}

}  // namespace

Violations RenderOptions::validate() const {
  Checks c;
  c.inRange("marker_peak_dn", marker_peak_dn, 1.0, 1000.0)
      .inRange("blur_sigma_px", blur_sigma_px, 0.2, 5.0)
      .inRange("supersampling", supersampling, 1, 16)
      .inRange("halo_fraction", halo_fraction, 0.0, 1.0)
      .inRange("halo_sigma_rel", halo_sigma_rel, 0.1, 10.0)
      .inRange("shot_noise_gain", shot_noise_gain, 0.0, 10.0)
      .inRange("read_noise_dn", read_noise_dn, 0.0, 15.0)
      .inRange("black_level_dn", black_level_dn, -50.0, 100.0)
      .inRange("scene_ambient_dn", scene_ambient_dn, 0.0, 255.0)
      .inRange("scene_max_dn", scene_max_dn, 0.0, 255.0)
      .inRange("scene_gamma", scene_gamma, 0.1, 10.0)
      .inRange("scene_cells", scene_cells, 1, 512)
      .inRange("noise_pool_frames", noise_pool_frames, 2, 16)
      .inRange("motion_blur_step_px", motion_blur_step_px, 0.05, 10.0)
      .inRange("max_motion_substeps", max_motion_substeps, 1, 256)
      .positive("reflection_min_diameter", reflection_min_diameter)
      .atLeast("reflection_max_diameter", reflection_max_diameter, reflection_min_diameter)
      .inRange("reflection_min_peak_dn", reflection_min_peak_dn, 0.0, 1000.0)
      .atLeast("reflection_max_peak_dn", reflection_max_peak_dn, reflection_min_peak_dn)
      .positive("glint_min_radius_px", glint_min_radius_px)
      .atLeast("glint_max_radius_px", glint_max_radius_px, glint_min_radius_px)
      .inRange("glint_min_peak_dn", glint_min_peak_dn, 0.0, 1000.0)
      .atLeast("glint_max_peak_dn", glint_max_peak_dn, glint_min_peak_dn);
  return c.take();
}

namespace {

Rig scenarioRig(Rig rig, const ScenarioSpec& spec) {
  if (spec.camera1_tilt_deg != 0.0 && rig.cameraCount() > 1)
    rig.camera(1).T_world_cam.linear() *=
        Eigen::AngleAxisd(degToRad(spec.camera1_tilt_deg), Vec3::UnitX()).toRotationMatrix();
  return rig;
}

/// Whether a sweep may aim at p (ScenarioSpec::sweep_view_margin).
bool inCommonView(const Rig& rig, const ScenarioSpec& spec, const Vec3& p) {
  if (spec.sweep_view_margin < 0.0) return true;
  if (p.z() < spec.sweep_min_height) return false;
  for (CameraIndex c = 0; c < rig.cameraCount(); ++c) {
    const std::optional<Vec2> pixel = rig.project(c, p);
    const CameraModel& model = rig.camera(c).model;
    if (!pixel || !model.inImage(*pixel, spec.sweep_view_margin * std::max(model.width(), model.height())))
      return false;
  }
  return true;
}

}  // namespace

namespace {

bool allSet(const std::vector<std::array<bool, kMarkerCount>>& per_camera) {
  for (const auto& camera : per_camera)
    for (bool v : camera)
      if (!v) return false;
  return !per_camera.empty();
}

}  // namespace

bool FrameTruth::allVisible() const { return allSet(visible); }
bool FrameTruth::allDrawn() const { return allSet(drawn); }

Simulator::Simulator(Rig rig, GloveModel glove, ScenarioSpec spec, RenderOptions options)
    : rig_(scenarioRig(std::move(rig), spec)),
      glove_(std::move(glove)),
      script_(spec, [&](const Vec3& p) { return inCommonView(rig_, spec, p); }),
      options_(options) {
  throwIfInvalid("rig", validateStereoRig(rig_));
  throwIfInvalid("glove", glove_.validate());
  throwIfInvalid("RenderOptions", options_.validate());
  profile_ = blobProfileTable(options_.blur_sigma_px);

  const std::uint64_t seed = spec.seed;
  Random rng(hashKey(seed, detail::kStreamReflections));
  // Static reflections: watch faces, table clutter, the rig's frame — anywhere in the workspace
  // from the table top up to 0.3 m.
  for (int i = 0; i < spec.static_reflections; ++i) {
    reflections_.emplace_back(rng.uniform(-0.35, 0.35), rng.uniform(-0.35, 0.35),
                              rng.uniform(0.0, 0.3));
    reflection_diameters_.push_back(
        rng.uniform(options_.reflection_min_diameter, options_.reflection_max_diameter));
    reflection_peaks_.push_back(
        rng.uniform(options_.reflection_min_peak_dn, options_.reflection_max_peak_dn));
  }

  Random normals(hashKey(seed, detail::kStreamShotNoise));
  standard_normals_.resize(kNormalTableSize);
  for (float& v : standard_normals_) v = static_cast<float>(normals.normal());

  size_t max_pixels = 0;
  canvases_.resize(static_cast<size_t>(rig_.cameraCount()));
  for (CameraIndex c = 0; c < rig_.cameraCount(); ++c) {
    const int w = rig_.camera(c).model.width();
    const int h = rig_.camera(c).model.height();
    const size_t pixels = static_cast<size_t>(w) * static_cast<size_t>(h);
    max_pixels = std::max(max_pixels, pixels);
    // Dim static scene: a coarse random field, smoothly interpolated and shaped by a power law
    // so that most of the image stays near black (docs/realism.md).
    Random scene_rng(hashKey(seed, detail::kStreamScene, static_cast<std::uint64_t>(c)));
    const int cells_x = options_.scene_cells;
    const int cells_y = std::max(1, static_cast<int>(std::lround(options_.scene_cells * h / static_cast<double>(w))));
    cv::Mat coarse(cells_y + 2, cells_x + 2, CV_32F);
    for (int y = 0; y < coarse.rows; ++y)
      for (int x = 0; x < coarse.cols; ++x)
        coarse.at<float>(y, x) = static_cast<float>(scene_rng.uniform());
    cv::Mat fine;
    cv::resize(coarse, fine, cv::Size(w + 2 * w / cells_x, h + 2 * h / cells_y), 0, 0,
               cv::INTER_CUBIC);
    CameraCanvas& canvas = canvases_[static_cast<size_t>(c)];
    canvas.scene.resize(pixels);
    canvas.clean_background.resize(pixels);
    canvas.noise_sigma.resize(pixels);
    canvas.signal.assign(pixels, 0.0f);
    const int ox = w / cells_x;
    const int oy = h / cells_y;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const double u = std::clamp(static_cast<double>(fine.at<float>(y + oy, x + ox)), 0.0, 1.0);
        const double level =
            options_.scene_ambient_dn + options_.scene_max_dn * std::pow(u, options_.scene_gamma);
        const size_t i = static_cast<size_t>(y) * static_cast<size_t>(w) + static_cast<size_t>(x);
        canvas.scene[i] = clampToByte(level);
        canvas.clean_background[i] = clampToByte(level + static_cast<double>(std::lround(options_.black_level_dn)));
        const double sigma = std::sqrt(options_.read_noise_dn * options_.read_noise_dn +
                                       options_.shot_noise_gain * level);
        canvas.noise_sigma[i] = clampToByte(detail::kNoiseFixedPoint * sigma);
      }
    }
  }
  if (!options_.noise_free) {
    Random pool_rng(hashKey(seed, detail::kStreamNoisePool));
    noise_pool_.resize(max_pixels * static_cast<size_t>(options_.noise_pool_frames));
    for (std::int8_t& v : noise_pool_)
      v = static_cast<std::int8_t>(
          std::clamp(std::lround(detail::kNoiseFixedPoint * pool_rng.normal()), -127L, 127L));
  }
}

Simulator::~Simulator() = default;
Simulator::Simulator(Simulator&&) noexcept = default;
Simulator& Simulator::operator=(Simulator&&) noexcept = default;

TimeNs Simulator::frameTime(int index) const {
  return static_cast<TimeNs>(std::llround(index * 1e9 / spec().fps));
}

std::optional<std::pair<Vec2, double>> Simulator::projectBall(CameraIndex camera,
                                                              const Vec3& p_world,
                                                              double diameter) const {
  Mat23 J;
  const std::optional<Vec2> px = rig_.project(camera, p_world, &J);
  if (!px) return std::nullopt;
  // Local magnification (perspective, obliquity and lens distortion) from the Jacobian:
  // the geometric mean of its singular values.
  const double det = (J * J.transpose()).determinant();
  return std::make_pair(*px, 0.5 * diameter * std::pow(std::max(det, 0.0), 0.25));
}

void Simulator::clutter(int index, CameraIndex camera, std::vector<ClutterBlob>& out) const {
  out.clear();
  const RigCamera& cam = rig_.camera(camera);
  for (size_t i = 0; i < reflections_.size(); ++i) {
    const auto ball = projectBall(camera, reflections_[i], reflection_diameters_[i]);
    if (!ball || !cam.model.inImage(ball->first, -ball->second)) continue;
    out.push_back({ball->first, ball->second, reflection_peaks_[i], true});
  }
  Random rng(hashKey(spec().seed, detail::kStreamGlints, static_cast<std::uint64_t>(index),
                     static_cast<std::uint64_t>(camera)));
  for (int i = 0; i < spec().glints_per_image; ++i) {
    ClutterBlob g;
    g.centre_px = Vec2(rng.uniform(0.0, cam.model.width() - 1.0),
                       rng.uniform(0.0, cam.model.height() - 1.0));
    g.radius_px = rng.uniform(options_.glint_min_radius_px, options_.glint_max_radius_px);
    g.peak_dn = rng.uniform(options_.glint_min_peak_dn, options_.glint_max_peak_dn);
    out.push_back(g);
  }
}

void Simulator::truthInto(int index, FrameTruth& truth) const {
  const int cameras = rig_.cameraCount();
  truth.index = index;
  truth.t_ns = frameTime(index);
  const double t = static_cast<double>(truth.t_ns) * 1e-9;
  const MotionSample sample = script_.sample(t);
  truth.pose = sample.pose;
  truth.grab = sample.grab;
  truth.markers = markerPositions(glove_, sample.pose);
  truth.T_world_tip = tipPose(glove_, sample.pose);
  truth.projected_px.resize(static_cast<size_t>(cameras));
  truth.radius_px.resize(static_cast<size_t>(cameras));
  truth.occluded.resize(static_cast<size_t>(cameras));
  truth.visible.resize(static_cast<size_t>(cameras));
  truth.drawn.resize(static_cast<size_t>(cameras));
  std::vector<ClutterBlob> clutter_blobs;
  for (CameraIndex c = 0; c < cameras; ++c) {
    const auto ci = static_cast<size_t>(c);
    const CameraModel& model = rig_.camera(c).model;
    truth.occluded[ci] = script_.hidden(c, t);
    std::array<bool, kMarkerCount> in_image{};
    for (int m = 0; m < kMarkerCount; ++m) {
      const auto mi = static_cast<size_t>(m);
      const auto ball = projectBall(c, truth.markers[mi], glove_.ball_diameter);
      if (ball) {
        truth.projected_px[ci][mi] = ball->first;
        truth.radius_px[ci][mi] = ball->second;
        in_image[mi] = model.inImage(ball->first, ball->second + 1.0);
      } else {
        truth.projected_px[ci][mi] = Vec2::Constant(std::nan(""));
        truth.radius_px[ci][mi] = 0.0;
      }
    }
    clutter(index, c, clutter_blobs);
    for (int m = 0; m < kMarkerCount; ++m) {
      const auto mi = static_cast<size_t>(m);
      bool ok = in_image[mi] && !truth.occluded[ci][mi];
      truth.drawn[ci][mi] = ok;
      const Vec2& p = truth.projected_px[ci][mi];
      const double r = truth.radius_px[ci][mi];
      for (int o = 0; ok && o < kMarkerCount; ++o) {
        const auto oi = static_cast<size_t>(o);
        if (o == m || truth.occluded[ci][oi] || truth.radius_px[ci][oi] <= 0.0) continue;
        ok = (p - truth.projected_px[ci][oi]).norm() >= r + truth.radius_px[ci][oi] + 1.0;
      }
      for (const ClutterBlob& b : clutter_blobs) {
        if (!ok) break;
        ok = (p - b.centre_px).norm() >= r + b.radius_px + 1.0;
      }
      truth.visible[ci][mi] = ok;
    }
  }
}

FrameTruth Simulator::truth(int index) const {
  FrameTruth t;
  truthInto(index, t);
  return t;
}

void Simulator::drawDisc(const Vec2& centre, double radius, double peak, double weight,
                         CameraCanvas& canvas, int width, int height) {
  const BlobProfileTable& profile = *profile_;
  const double support = profile.support(radius);
  if (peak * weight <= 0.0) return;
  const int x0 = std::max(0, static_cast<int>(std::floor(centre.x() - support - 1.0)));
  const int y0 = std::max(0, static_cast<int>(std::floor(centre.y() - support - 1.0)));
  const int x1 = std::min(width - 1, static_cast<int>(std::ceil(centre.x() + support + 1.0)));
  const int y1 = std::min(height - 1, static_cast<int>(std::ceil(centre.y() + support + 1.0)));
  if (x0 > x1 || y0 > y1) return;
  canvas.dirty.push_back({x0, y0, x1, y1});
  // This disc's radial profile, resampled once so the per-sample lookup is one-dimensional.
  const double step = profile.distance_step_px;
  const double empty_outside = support + kHalfPixelDiagonal;
  // Sub-samples of a pixel reach half a pixel diagonal beyond its centre.
  const size_t samples =
      static_cast<size_t>(std::ceil((empty_outside + kHalfPixelDiagonal) / step)) + 2;
  disc_profile_.resize(samples);
  for (size_t k = 0; k < samples; ++k)
    disc_profile_[k] = static_cast<float>(peak * weight * profile(radius, static_cast<double>(k) * step));
  const float* table = disc_profile_.data();
  const double inv_step = 1.0 / step;
  auto at = [table, inv_step](double distance) {
    const double u = distance * inv_step;
    const auto k = static_cast<size_t>(u);
    const double f = u - static_cast<double>(k);
    return table[k] + f * (table[k + 1] - table[k]);
  };
  const int n = options_.supersampling;
  const double inv_n = 1.0 / n;
  const double flat_inside = radius - 4.0 * profile.sigma_px - kHalfPixelDiagonal;
  for (int y = y0; y <= y1; ++y) {
    float* row = canvas.signal.data() + static_cast<std::ptrdiff_t>(y) * width;
    const double dy = y - centre.y();
    for (int x = x0; x <= x1; ++x) {
      const double dx = x - centre.x();
      const double d = std::sqrt(dx * dx + dy * dy);
      if (d >= empty_outside) continue;
      double value;
      if (d <= flat_inside) {
        value = at(d);
      } else {
        // Integrate over the pixel area: the profile varies within the pixel near the edge.
        double sum = 0.0;
        for (int sy = 0; sy < n; ++sy) {
          const double py = dy + (sy + 0.5) * inv_n - 0.5;
          for (int sx = 0; sx < n; ++sx) {
            const double px = dx + (sx + 0.5) * inv_n - 0.5;
            sum += at(std::sqrt(px * px + py * py));
          }
        }
        value = sum * inv_n * inv_n;
      }
      row[x] += static_cast<float>(value);
    }
  }
}

void Simulator::drawHalo(const Vec2& centre, double radius, double peak, CameraCanvas& canvas,
                         int width, int height) {
  if (options_.halo_fraction <= 0.0) return;
  const double sigma = options_.halo_sigma_rel * radius;
  const double extent = kHaloExtentSigmas * sigma;
  const int x0 = std::max(0, static_cast<int>(std::floor(centre.x() - extent)));
  const int y0 = std::max(0, static_cast<int>(std::floor(centre.y() - extent)));
  const int x1 = std::min(width - 1, static_cast<int>(std::ceil(centre.x() + extent)));
  const int y1 = std::min(height - 1, static_cast<int>(std::ceil(centre.y() + extent)));
  if (x0 > x1 || y0 > y1) return;
  canvas.dirty.push_back({x0, y0, x1, y1});
  // exp(−q/2) tabulated over q = d²/σ² in [0, extent²/σ²].
  static const std::vector<float> halo_table = [] {
    std::vector<float> t(kHaloTableSize + 1);
    for (int i = 0; i <= kHaloTableSize; ++i) {
      const double q = i * kHaloExtentSigmas * kHaloExtentSigmas / kHaloTableSize;
      t[static_cast<size_t>(i)] = static_cast<float>(std::exp(-0.5 * q));
    }
    return t;
  }();
  const double amplitude = options_.halo_fraction * peak;
  const double to_index = kHaloTableSize / (extent * extent);
  for (int y = y0; y <= y1; ++y) {
    float* row = canvas.signal.data() + static_cast<std::ptrdiff_t>(y) * width;
    const double dy = y - centre.y();
    for (int x = x0; x <= x1; ++x) {
      const double dx = x - centre.x();
      const double q = (dx * dx + dy * dy) * to_index;
      if (q >= kHaloTableSize) continue;
      row[x] += static_cast<float>(amplitude * halo_table[static_cast<size_t>(q)]);
    }
  }
}

double Simulator::discPeak(double blob_peak) const {
  // The halo is part of the measured plateau, so the disc carries the rest.
  return blob_peak * (1.0 - options_.halo_fraction);
}

void Simulator::finish(int index, CameraIndex camera, CameraCanvas& canvas, Image& image) {
  const int width = image.width_px;
  const bool noisy = !options_.noise_free && options_.shot_noise_gain > 0.0;
  Random rng(hashKey(spec().seed, detail::kStreamShotNoise, static_cast<std::uint64_t>(index),
                     static_cast<std::uint64_t>(camera)));
  for (const Rect& r : canvas.dirty) {
    for (int y = r.y0; y <= r.y1; ++y) {
      float* signal = canvas.signal.data() + static_cast<std::ptrdiff_t>(y) * width;
      std::uint8_t* out = image.row(y);
      for (int x = r.x0; x <= r.x1; ++x) {
        const double s = signal[x];
        if (s == 0.0) continue;  // not drawn, or already finished by an overlapping rectangle
        signal[x] = 0.0f;
        double v = out[x] + s;
        if (noisy) {
          const float z = standard_normals_[static_cast<size_t>(rng.next() >> 48)];
          v += z * std::sqrt(options_.shot_noise_gain * s);
        }
        out[x] = clampToByte(v);
      }
    }
  }
  canvas.dirty.clear();
}

void Simulator::renderCamera(int index, CameraIndex camera, const FrameTruth& truth,
                             Image& image) {
  const CameraModel& model = rig_.camera(camera).model;
  const int w = model.width();
  const int h = model.height();
  if (image.width_px != w || image.height_px != h) image = Image(w, h);
  CameraCanvas& canvas = canvases_[static_cast<size_t>(camera)];
  const size_t pixels = static_cast<size_t>(w) * static_cast<size_t>(h);

  // Background: static scene plus read noise from the pool at a random offset.
  const std::uint8_t* scene = canvas.scene.data();
  std::uint8_t* out = image.pixels.data();
  if (noise_pool_.empty()) {
    std::memcpy(out, canvas.clean_background.data(), pixels);
  } else {
    Random rng(hashKey(spec().seed, detail::kStreamNoiseOffset, static_cast<std::uint64_t>(index),
                       static_cast<std::uint64_t>(camera)));
    const std::int8_t* noise = noise_pool_.data() + rng.below(noise_pool_.size() - pixels + 1);
    detail::composeBackground(scene, canvas.noise_sigma.data(), noise,
                              static_cast<int>(std::lround(options_.black_level_dn)), out, pixels);
  }

  // Markers, motion-blurred: the exposure is split into sub-steps along the image path.
  const double t_mid = static_cast<double>(truth.t_ns) * 1e-9;
  const double exposure = spec().exposure_s;
  const auto ci = static_cast<size_t>(camera);
  int substeps = 1;
  {
    const MarkerSet start = markerPositions(glove_, script_.sample(t_mid - 0.5 * exposure).pose);
    const MarkerSet end = markerPositions(glove_, script_.sample(t_mid + 0.5 * exposure).pose);
    for (int m = 0; m < kMarkerCount; ++m) {
      const auto a = rig_.project(camera, start[static_cast<size_t>(m)]);
      const auto b = rig_.project(camera, end[static_cast<size_t>(m)]);
      if (!a || !b) continue;
      const double path = (*b - *a).norm();
      substeps = std::max(substeps, static_cast<int>(std::ceil(path / options_.motion_blur_step_px)));
    }
    substeps = std::min(substeps, options_.max_motion_substeps);
  }
  const double weight = 1.0 / substeps;
  for (int k = 0; k < substeps; ++k) {
    const double t = t_mid + exposure * ((k + 0.5) / substeps - 0.5);
    const MarkerSet markers =
        substeps == 1 ? truth.markers : markerPositions(glove_, script_.sample(t).pose);
    for (int m = 0; m < kMarkerCount; ++m) {
      if (truth.occluded[ci][static_cast<size_t>(m)]) continue;
      const auto ball = projectBall(camera, markers[static_cast<size_t>(m)], glove_.ball_diameter);
      if (!ball) continue;
      drawDisc(ball->first, ball->second, discPeak(options_.marker_peak_dn), weight, canvas, w, h);
    }
  }
  for (int m = 0; m < kMarkerCount; ++m) {
    const auto mi = static_cast<size_t>(m);
    if (truth.occluded[ci][mi] || truth.radius_px[ci][mi] <= 0.0) continue;
    drawHalo(truth.projected_px[ci][mi], truth.radius_px[ci][mi], options_.marker_peak_dn,
             canvas, w, h);
  }

  clutter(index, camera, clutter_scratch_);
  for (const ClutterBlob& b : clutter_scratch_) {
    if (b.static_reflection) {
      drawDisc(b.centre_px, b.radius_px, discPeak(b.peak_dn), 1.0, canvas, w, h);
      drawHalo(b.centre_px, b.radius_px, b.peak_dn, canvas, w, h);
    } else {
      drawDisc(b.centre_px, b.radius_px, b.peak_dn, 1.0, canvas, w, h);
    }
  }
  finish(index, camera, canvas, image);
}

void Simulator::render(int index, std::vector<Image>& images, FrameTruth& truth) {
  truthInto(index, truth);
  images.resize(static_cast<size_t>(rig_.cameraCount()));
  for (CameraIndex c = 0; c < rig_.cameraCount(); ++c)
    renderCamera(index, c, truth, images[static_cast<size_t>(c)]);
}

}  // namespace fingertrack::sim
