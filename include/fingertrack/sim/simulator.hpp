#pragma once
// Deterministic simulator of an 8-bit IR stereo rig with ground truth. Any frame can be rendered
// in any order: every random choice is a function of (seed, frame index, camera). Rendering is
// fast enough for benchmarks: the background is combined from a precomputed per-camera scene and
// a shared noise pool at a random offset, and only patches around blobs are rendered.
// docs/simulator.md describes the model, docs/realism.md how it was fitted to real frames.
#include <array>
#include <memory>
#include <optional>
#include <utility>
#include <vector>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/image.hpp"
#include "fingertrack/model/glove.hpp"
#include "fingertrack/sim/motion.hpp"
#include "fingertrack/sim/scenario.hpp"
#include "fingertrack/sim/sim_rig.hpp"

namespace fingertrack::sim {

/// Sensor and optics model. Defaults are fitted to real IR webcam frames (docs/realism.md).
struct RenderOptions {
  /// No sensor noise at all (background = scene + black level, blobs noise-free).
  bool noise_free = false;

  /// Marker plateau before noise and saturation (8-bit DN); noise pushes part of it to 255.
  double marker_peak_dn = 249.0;
  /// Optical blur: the projected disc is convolved with a Gaussian of this sigma.
  double blur_sigma_px = 0.7;
  /// Sub-samples per pixel side used to integrate the profile over the pixel area.
  int supersampling = 4;
  /// Faint halo around bright blobs: Gaussian of peak halo_fraction · blob peak and sigma
  /// halo_sigma_rel · blob radius.
  double halo_fraction = 0.18;
  double halo_sigma_rel = 1.5;

  /// Shot noise variance per DN of signal (DN² / DN) and read noise sigma (DN).
  double shot_noise_gain = 0.12;
  double read_noise_dn = 0.6;
  /// Offset added before clamping to 0..255 (rounded to whole DN); negative means dark areas
  /// read exactly 0, as on the real sensor.
  double black_level_dn = -1.0;
  /// Dim static scene (table, person): uniform ambient level plus smooth random structure of
  /// up to scene_max_dn.
  double scene_ambient_dn = 1.5;
  double scene_max_dn = 46.0;
  /// Exponent shaping the scene histogram: larger = darker, sparser structure.
  double scene_gamma = 5.0;
  /// Scene structure size: the random field has this many cells across the image.
  int scene_cells = 14;
  /// Number of image-sized noise frames in the pool.
  int noise_pool_frames = 3;

  /// Motion blur: one sub-step per this many pixels of image motion during the exposure.
  double motion_blur_step_px = 0.35;
  int max_motion_substeps = 24;

  /// Static reflections: world diameter range (m) and peak range (DN).
  double reflection_min_diameter = 0.003;
  double reflection_max_diameter = 0.008;
  double reflection_min_peak_dn = 140.0;
  double reflection_max_peak_dn = 255.0;
  /// Transient glints: image radius range (px) and peak range (DN).
  double glint_min_radius_px = 0.8;
  double glint_max_radius_px = 4.0;
  double glint_min_peak_dn = 90.0;
  double glint_max_peak_dn = 255.0;

  Violations validate() const;
};

struct FrameTruth {
  int index = 0;
  /// Mid-exposure time.
  TimeNs t_ns = 0;
  ChainPose pose;
  /// World positions of p0..p3 at mid-exposure.
  MarkerSet markers{};
  Pose3 T_world_tip = Pose3::Identity();
  bool grab = false;
  /// Per camera: distorted pixel of each marker centre at mid-exposure.
  std::vector<std::array<Vec2, kMarkerCount>> projected_px;
  /// Per camera: rendered disc radius of each marker (before blur), pixels.
  std::vector<std::array<double, kMarkerCount>> radius_px;
  /// Per camera: the scenario hid the marker in this view (it is not drawn).
  std::vector<std::array<bool, kMarkerCount>> occluded;
  /// Per camera: in the image, not occluded and not merged with another drawn blob (centre
  /// distance < radius sum + 1 px, against markers and clutter alike).
  std::vector<std::array<bool, kMarkerCount>> visible;
  /// Per camera: in the image and not occluded, merged with another blob or not.
  std::vector<std::array<bool, kMarkerCount>> drawn;

  bool allVisible() const;
  /// Every marker drawn in every view; with !allVisible() at least one merges with another blob.
  bool allDrawn() const;
};

/// A clutter blob drawn in one image: a static reflection or a transient glint.
struct ClutterBlob {
  Vec2 centre_px{0, 0};
  double radius_px = 0.0;
  double peak_dn = 0.0;
  bool static_reflection = false;
};

struct BlobProfileTable;

class Simulator {
 public:
  /// Throws InputError when the rig, glove, spec or options are invalid.
  Simulator(Rig rig, GloveModel glove, ScenarioSpec spec, RenderOptions options = {});
  ~Simulator();
  Simulator(Simulator&&) noexcept;
  Simulator& operator=(Simulator&&) noexcept;

  /// The rig as rendered: the one given, with camera 1 tilted by the scenario's camera1_tilt_deg.
  const Rig& rig() const { return rig_; }
  const GloveModel& glove() const { return glove_; }
  const ScenarioSpec& spec() const { return script_.spec(); }
  const MotionScript& script() const { return script_; }
  const RenderOptions& options() const { return options_; }
  int frameCount() const { return script_.spec().frames; }
  TimeNs frameTime(int index) const;

  /// Ground truth of a frame without rendering (cheap).
  FrameTruth truth(int index) const;
  /// Clutter blobs of a frame in one camera (static reflections in view, then glints).
  void clutter(int index, CameraIndex camera, std::vector<ClutterBlob>& out) const;
  /// Renders all cameras of frame `index` into `images` (resized to the rig, memory reused).
  void render(int index, std::vector<Image>& images, FrameTruth& truth);

  /// World positions of the static reflections.
  const std::vector<Vec3>& staticReflections() const { return reflections_; }

 private:
  struct Rect {
    int x0, y0, x1, y1;  // inclusive
  };
  struct CameraCanvas {
    /// Static scene without black level and noise.
    std::vector<std::uint8_t> scene;
    /// Scene with the black level applied, clamped: the whole background when noise_free.
    std::vector<std::uint8_t> clean_background;
    /// Per-pixel background noise sigma (read and shot noise of the scene), fixed point.
    std::vector<std::uint8_t> noise_sigma;
    std::vector<float> signal;
    std::vector<Rect> dirty;
  };

  void truthInto(int index, FrameTruth& truth) const;
  void renderCamera(int index, CameraIndex camera, const FrameTruth& truth, Image& image);
  void drawMarker(int index, CameraIndex camera, int marker, CameraCanvas& canvas);
  void drawDisc(const Vec2& centre, double radius, double peak, double weight,
                CameraCanvas& canvas, int width, int height);
  void drawHalo(const Vec2& centre, double radius, double peak, CameraCanvas& canvas, int width,
                int height);
  double discPeak(double blob_peak) const;
  void finish(int index, CameraIndex camera, CameraCanvas& canvas, Image& image);
  std::optional<std::pair<Vec2, double>> projectBall(CameraIndex camera, const Vec3& p_world,
                                                     double diameter) const;

  Rig rig_;
  GloveModel glove_;
  MotionScript script_;
  RenderOptions options_;
  std::shared_ptr<const BlobProfileTable> profile_;
  std::vector<Vec3> reflections_;
  std::vector<double> reflection_diameters_;
  std::vector<double> reflection_peaks_;
  std::vector<std::int8_t> noise_pool_;
  std::vector<float> standard_normals_;
  std::vector<CameraCanvas> canvases_;
  std::vector<ClutterBlob> clutter_scratch_;
  std::vector<float> disc_profile_;
};

}  // namespace fingertrack::sim
