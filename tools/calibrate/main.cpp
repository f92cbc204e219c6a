// fingertrack-calibrate: stereo self-calibration from one waved marker (docs/calibration.md).
// Live from any source the daemon opens, offline from a points file or a blobs: log, or writes
// a simulated points file to try it; optionally places the table frame and writes a report.
#include <poll.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <future>
#include <memory>
#include <optional>
#include <sstream>

#include <CLI/CLI.hpp>

#include "blobs_log.hpp"
#include "fingertrack/calibration/ball_simulation.hpp"
#include "fingertrack/calibration/capture.hpp"
#include "fingertrack/calibration/glove_fitting.hpp"
#include "fingertrack/calibration/report.hpp"
#include "fingertrack/calibration/self_calibration.hpp"
#include "fingertrack/calibration/table_frame.hpp"
#include "fingertrack/calibration/wave_simulation.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/daemon/daemon.hpp"
#include "fingertrack/sim/sim_rig.hpp"

namespace {

using namespace fingertrack;
using namespace fingertrack::calibration;

std::atomic<bool> g_stop{false};
extern "C" void onSignal(int) { g_stop = true; }

void parseImageSize(const std::string& text, SelfCalibrationOptions& options) {
  const auto x = text.find('x');
  try {
    size_t end_w = 0, end_h = 0;
    if (x == std::string::npos) throw std::invalid_argument("no x");
    options.width_px = std::stoi(text.substr(0, x), &end_w);
    options.height_px = std::stoi(text.substr(x + 1), &end_h);
    if (end_w != x || end_h != text.size() - x - 1) throw std::invalid_argument("trailing");
  } catch (const std::exception&) {
    throw InputError("command line", "--image-size", text, "must be WIDTHxHEIGHT in pixels, e.g. 1280x1024");
  }
}

std::vector<std::string> splitCommas(const std::string& text) {
  std::vector<std::string> parts;
  std::stringstream in(text);
  for (std::string part; std::getline(in, part, ',');) parts.push_back(part);
  return parts;
}

/// Enter on a terminal stops a capture; without a terminal (tests, pipes) only the limits do.
bool enterPressed() {
  if (!isatty(STDIN_FILENO)) return false;
  pollfd in{STDIN_FILENO, POLLIN, 0};
  if (poll(&in, 1, 0) <= 0) return false;
  char buffer[256];
  return read(STDIN_FILENO, buffer, sizeof buffer) > 0;
}

void waitForEnter(const std::string& prompt) {
  std::printf("%s", prompt.c_str());
  std::fflush(stdout);
  if (!isatty(STDIN_FILENO)) {
    std::printf("\n");
    return;
  }
  char buffer[256];
  if (read(STDIN_FILENO, buffer, sizeof buffer) < 0) g_stop = true;
}

/// "estimate from N samples: …" for the progress display, from a solve on a copy.
std::string estimateLine(std::vector<PointSample> samples, SelfCalibrationOptions options) {
  char line[256];
  try {
    const SelfCalibrationResult r = selfCalibrate(samples, options, "estimate");
    std::snprintf(line, sizeof line,
                  "estimate from %zu samples: f0 %.1f px (± %.2f %%), f1 %.1f px (± %.2f %%), RMS %.3f / %.3f px, "
                  "%d outliers",
                  samples.size(), r.cameras[0].focal_px, r.cameras[0].focal_sigma_pct, r.cameras[1].focal_px,
                  r.cameras[1].focal_sigma_pct, r.cameras[0].rms_px, r.cameras[1].rms_px, r.outliers);
  } catch (const InputError& error) {
    // One terminal line: the rule's first clause says enough while the capture goes on.
    const std::string rule = error.rule().substr(0, error.rule().find(';'));
    std::snprintf(line, sizeof line, "estimate from %zu samples: not determined yet (%s)", samples.size(),
                  rule.substr(0, 100).c_str());
  }
  return line;
}

/// Redraws the progress in place on a terminal; elsewhere prints the bar at every tenth.
class ProgressDisplay {
 public:
  explicit ProgressDisplay(SelfCalibrationOptions solver) : solver_(std::move(solver)), tty_(isatty(STDOUT_FILENO) != 0) {}
  ~ProgressDisplay() {
    if (estimate_.valid()) estimate_.wait();
  }

  void update(const WaveCapture& capture, bool final = false) {
    pollEstimate(capture);
    const auto now = std::chrono::steady_clock::now();
    if (!final && now < next_draw_) return;
    next_draw_ = now + std::chrono::milliseconds(100);
    std::string text = progressText(capture);
    if (!estimate_text_.empty()) text += estimate_text_ + "\n";
    if (tty_) {
      if (lines_ > 0) std::printf("\x1b[%dA\x1b[J", lines_);
      std::fputs(text.c_str(), stdout);
      lines_ = static_cast<int>(std::count(text.begin(), text.end(), '\n'));
    } else {
      const auto tenth = 10 * capture.counts().kept / capture.options().target_samples;
      if (final) {
        std::fputs(text.c_str(), stdout);
      } else if (tenth > printed_tenth_) {
        printed_tenth_ = tenth;
        std::fputs(text.substr(0, text.find('\n') + 1).c_str(), stdout);
      }
    }
    std::fflush(stdout);
  }

 private:
  void pollEstimate(const WaveCapture& capture) {
    if (estimate_.valid() && estimate_.wait_for(std::chrono::seconds(0)) == std::future_status::ready)
      estimate_text_ = estimate_.get();
    const std::size_t n = capture.samples().size();
    const auto enough = static_cast<std::size_t>(std::max(300, solver_.min_samples));
    if (estimate_.valid() || n < enough || n < next_estimate_at_) return;
    next_estimate_at_ = n + std::max<std::size_t>(250, n / 5);
    estimate_ = std::async(std::launch::async, estimateLine, capture.samples(), solver_);
  }

  SelfCalibrationOptions solver_;
  bool tty_;
  int lines_ = 0;
  std::int64_t printed_tenth_ = 0;
  std::chrono::steady_clock::time_point next_draw_{};
  std::future<std::string> estimate_;
  std::string estimate_text_;
  std::size_t next_estimate_at_ = 0;
};

/// --source blobs:FILE: the recorded (already masked) blobs go through the same selection.
CaptureEnd captureFromBlobsLog(const std::string& path, WaveCapture& capture, ProgressDisplay& progress) {
  CaptureEnd end = CaptureEnd::kEndOfData;
  forEachRecordedFrame(path, "--source", [&](TimeNs t_ns, std::span<const std::vector<Blob>> blobs) {
    if (blobs.size() == 2) capture.addBlobs(t_ns, blobs);
    progress.update(capture);
    if (g_stop) end = CaptureEnd::kStopped;
    else if (capture.targetReached()) end = CaptureEnd::kTarget;
    else if (capture.timeUp()) end = CaptureEnd::kTimeUp;
    return end == CaptureEnd::kEndOfData;
  });
  return end;
}

struct LiveSettings {
  std::string config_file;
  std::string source;
  double rate = 0.0;
  std::string record_path;
};

/// Opens the source as fingertrackd does (its config file for camera settings, if given).
std::unique_ptr<FrameSource> openCaptureSource(const LiveSettings& live) {
  DaemonConfig config = live.config_file.empty() ? DaemonConfig{} : loadDaemonConfig(live.config_file);
  config.source = live.source;
  config.sim.rate = live.rate;
  config.replay_rate = live.rate;
  throwIfInvalid("command line", config.validate());
  if (config.aravis_trigger && *config.aravis_trigger == "software")
    throw InputError("command line", "source.aravis.trigger", "software",
                     "is not fired by fingertrack-calibrate; use free_run or a hardware trigger line");
  std::unique_ptr<FrameSource> source = openSource(config, 2);
  source->start();
  return source;
}

/// A capture from a started source, shown live; records its blobs when asked.
CaptureEnd captureFromSource(FrameSource& source, WaveCapture& capture, ProgressDisplay& progress,
                             BlobsLogWriter* recorder) {
  return runCapture(source, capture, g_stop, [&](const WaveCapture& c, TimeNs t_ns, std::span<const std::int64_t> sequences) {
    if (recorder && !c.learningMask())
      recorder->write(FrameMetadata{t_ns, source.wallOffsetNs(), sequences[0]}, c.lastBlobs(), sequences);
    if (enterPressed()) g_stop = true;
    progress.update(c);
  });
}

std::string withSuffix(const std::string& path, const std::string& suffix) {
  const std::filesystem::path p(path);
  return (p.parent_path() / (p.stem().string() + suffix + p.extension().string())).string();
}


/// Glove and wand: the known-distance captures, glove fitting and the comparison.
struct BallOptions {
  std::string glove_path = "config/glove.yaml";
  std::string glove_capture;
  std::string wand_capture;
  double wand_length_m = 0.0;
  std::string fit_glove_out;
  std::string pivot_capture;
  std::string compare_path;
};

double wandLength(const BallOptions& balls) {
  if (!(balls.wand_length_m > 0.0))
    throw InputError("command line", "--wand-length-m", formatValue(balls.wand_length_m),
                     "must be the wand's ball-to-ball length in metres (> 0)");
  return balls.wand_length_m;
}

/// --glove-capture and --wand-capture as the solver takes them.
std::vector<BallCapture> loadBallCaptures(const BallOptions& balls) {
  std::vector<BallCapture> captures;
  if (!balls.glove_capture.empty())
    captures.push_back({gloveLayout(loadGlove(balls.glove_path)),
                        readBlobFrames(blobsLogPath(balls.glove_capture, "--glove-capture"), "--glove-capture")});
  if (!balls.wand_capture.empty()) {
    const double length_m = wandLength(balls);
    captures.push_back(
        {wandLayout(length_m), readBlobFrames(blobsLogPath(balls.wand_capture, "--wand-capture"), "--wand-capture")});
  }
  return captures;
}

/// The calibration file holds only the rig; a comment says where its metric scale came from.
void noteScaleSource(const std::string& path, const SelfCalibrationResult& result) {
  std::ofstream out(path, std::ios::app);
  out << "# scale: " << result.scale_source;
  if (result.scale_source == "none") out << " (baseline 1, no metric scale: give --baseline-m or a glove or wand capture)";
  if (result.distance_baseline_m > 0)
    out << "; the known distances give the baseline " << result.distance_baseline_m << " +- "
        << result.distance_baseline_sigma_m << " m";
  out << "\n";
  if (!out) throw InputError(path, "scale", result.scale_source, "could not be noted in the calibration file");
}

/// "compared with REF: …" — focal lengths, principal points, rotation, translation direction, baseline.
std::string comparisonText(const Rig& rig, const std::string& reference_path) {
  const Rig reference = loadStereoCalibration(reference_path);
  std::string text = "compared with " + reference_path + ":";
  char part[160];
  for (CameraIndex c = 0; c < 2; ++c) {
    const auto& e = rig.camera(c).model.intrinsics();
    const auto& r = reference.camera(c).model.intrinsics();
    std::snprintf(part, sizeof part, " camera %d focal error %.4f %%, principal point %.3f px;", c,
                  100.0 * std::abs(e.fx_px - r.fx_px) / r.fx_px, Vec2(e.cx_px - r.cx_px, e.cy_px - r.cy_px).norm());
    text += part;
  }
  const Pose3 solved = rig.relativePose(0, 1);
  const Pose3 truth = reference.relativePose(0, 1);
  const double cosine = solved.translation().normalized().dot(truth.translation().normalized());
  std::snprintf(part, sizeof part,
                " rotation error %.4f deg, translation direction error %.4f deg, baseline error %.4f %%\n",
                radToDeg(Eigen::AngleAxisd(truth.linear().transpose() * solved.linear()).angle()),
                radToDeg(std::acos(std::clamp(cosine, -1.0, 1.0))),
                100.0 * std::abs(solved.translation().norm() - truth.translation().norm()) / truth.translation().norm());
  return text + part;
}

/// --fit-glove: the user's glove measured with a calibrated rig, written as a glove file.
void fitGloveCommand(const BallOptions& balls, const std::string& calibration_path) {
  if (calibration_path.empty())
    throw InputError("command line", "--calibration", "", "is required with --fit-glove (a metric calibration file)");
  if (balls.glove_capture.empty()) throw InputError("command line", "--glove-capture", "", "is required with --fit-glove");
  if (balls.pivot_capture.empty()) throw InputError("command line", "--pivot-capture", "", "is required with --fit-glove");
  const Rig rig = loadStereoCalibration(calibration_path);
  const GloveModel nominal = loadGlove(balls.glove_path);
  const std::vector<BlobFrame> moving =
      readBlobFrames(blobsLogPath(balls.glove_capture, "--glove-capture"), "--glove-capture");
  const std::vector<BlobFrame> pivot =
      readBlobFrames(blobsLogPath(balls.pivot_capture, "--pivot-capture"), "--pivot-capture");
  const GloveFit fit = fitGlove(rig, nominal, moving, pivot, {}, balls.glove_capture + " / " + balls.pivot_capture);
  std::fputs(formatGloveFit(fit).c_str(), stdout);
  saveGlove(balls.fit_glove_out, fit.glove);
  std::printf("wrote %s\n", balls.fit_glove_out.c_str());
}

/// The --simulate-* outputs of one run, all on the same simulated rig.
struct SimulationOutputs {
  std::string points, table, glove, wand, pivot, truth;
  int ball_frames = 500;
  bool any() const {
    return !points.empty() || !table.empty() || !glove.empty() || !wand.empty() || !pivot.empty() || !truth.empty();
  }
};

void writeBlobsLog(const std::string& path, const std::string& option, const SimulatedBallCapture& simulated) {
  {
    BlobsLogWriter writer(path, option);
    std::int64_t sequence = 0;
    for (const BlobFrame& frame : simulated.capture.frames) writer.write(frame, sequence++);
  }
  std::printf("wrote %zu %s frames to %s\n", simulated.capture.frames.size(), simulated.capture.layout.name.c_str(),
              path.c_str());
}

void simulate(const SimulationOutputs& out, const Rig& rig, const WaveOptions& wave, double marker_height_m,
              const BallOptions& balls) {
  if (!out.truth.empty()) {
    saveStereoCalibration(out.truth, rig);
    std::printf("wrote the simulated rig's calibration to %s (baseline %.4f m)\n", out.truth.c_str(),
                rig.relativePose(0, 1).translation().norm());
  }
  if (!out.points.empty()) {
    const SimulatedWave simulated = simulateWave(rig, wave);
    writePointsFile(out.points, simulated.samples);
    std::printf("wrote %zu samples to %s (image size %dx%d)\n", simulated.samples.size(), out.points.c_str(),
                rig.camera(0).model.width(), rig.camera(0).model.height());
  }
  if (!out.table.empty()) {
    const std::array<Vec3, 3> spots{Vec3(0, 0, marker_height_m), Vec3(0.2, 0, marker_height_m),
                                    Vec3(0, 0.2, marker_height_m)};
    const char* suffixes[3] = {"_origin.csv", "_x.csv", "_y.csv"};
    for (std::size_t k = 0; k < 3; ++k) {
      WaveOptions resting = wave;
      resting.samples = 60;
      resting.outlier_fraction = 0.0;
      // The marker lies still: only a millimetre of jitter around its spot.
      resting.box_min = spots[k] - Vec3::Constant(0.0005);
      resting.box_max = spots[k] + Vec3::Constant(0.0005);
      resting.seed = wave.seed + k;
      writePointsFile(out.table + suffixes[k], simulateWave(rig, resting).samples);
    }
    const Vec3 centre = rig.camera(0).T_world_cam.translation();
    std::printf("wrote %s_origin.csv, _x.csv, _y.csv; truth: camera 0 at (%.4f, %.4f, %.4f) m, baseline %.4f m\n",
                out.table.c_str(), centre.x(), centre.y(), centre.z(), rig.relativePose(0, 1).translation().norm());
  }
  BallCaptureOptions capture;
  capture.frames = out.ball_frames;
  capture.noise_px = wave.noise_px;
  capture.outlier_fraction = wave.outlier_fraction;
  capture.seed = wave.seed + 100;
  throwIfInvalid("command line", capture.validate());
  if (!out.glove.empty())
    writeBlobsLog(out.glove, "--simulate-glove-blobs", simulateGloveCapture(rig, loadGlove(balls.glove_path), capture));
  if (!out.wand.empty()) {
    capture.seed = wave.seed + 200;
    writeBlobsLog(out.wand, "--simulate-wand-blobs", simulateWandCapture(rig, wandLength(balls), capture));
  }
  if (!out.pivot.empty()) {
    capture.seed = wave.seed + 300;
    writeBlobsLog(out.pivot, "--simulate-pivot-blobs",
                  simulatePivotCapture(rig, loadGlove(balls.glove_path), Vec3(0.05, -0.03, 0.0), capture));
  }
  if (!out.points.empty() && out.glove.empty() && out.wand.empty() &&
      rig.camera(1).T_world_cam.isApprox(sim::makeRig().camera(1).T_world_cam))
    std::printf("the default rig's optical axes meet, so a wave alone leaves its focal lengths undetermined and "
                "the calibration refuses it: add a glove or wand capture, or --tilt-deg 20\n");
}


/// --capture-glove: after the wave, the gloved hand moving in view of the same source; frame sets
/// with exactly the layout's ball count in each camera (after the wave's mask) are kept.
BallCapture captureBallsLive(FrameSource& source, BallLayout layout, double seconds, const StaticMask* mask,
                             const std::string& record_path) {
  WaveCaptureOptions options;
  options.learn_mask = false;
  options.max_seconds = seconds;
  // The one-blob samples this capture also collects are not used: a bound, not a goal.
  options.target_samples = 100'000;
  WaveCapture capture(0, 0, options);
  if (mask) capture.setMask(*mask);
  std::unique_ptr<BlobsLogWriter> recorder;
  if (!record_path.empty()) recorder = std::make_unique<BlobsLogWriter>(record_path, "--record-glove");
  BallCapture balls{std::move(layout), {}};
  const auto wanted = static_cast<std::size_t>(balls.layout.balls);
  std::printf("capturing the %s for %.0f s: move it through the whole workspace, turning and bending it\n",
              balls.layout.name.c_str(), seconds);
  const CaptureEnd end = runCapture(source, capture, g_stop, [&](const WaveCapture& c, TimeNs t_ns,
                                                                 std::span<const std::int64_t> sequences) {
    const auto& blobs = c.lastBlobs();
    if (blobs.size() != 2 || blobs[0].size() != wanted || blobs[1].size() != wanted) return;
    BlobFrame& frame = balls.frames.emplace_back();
    frame.t_ns = t_ns;
    for (std::size_t camera = 0; camera < 2; ++camera)
      for (const Blob& blob : blobs[camera]) frame.blobs[camera].push_back(blob.centroid_px);
    if (recorder) recorder->write(FrameMetadata{t_ns, source.wallOffsetNs(), sequences[0]}, blobs, sequences);
    if (enterPressed()) g_stop = true;
  });
  std::printf("%s capture: %s, %zu of %lld frame sets with %zu blobs in each camera\n", balls.layout.name.c_str(),
              toString(end), balls.frames.size(), static_cast<long long>(capture.counts().sets), wanted);
  g_stop = false;
  return balls;
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"fingertrack-calibrate: stereo self-calibration by waving a single marker"};
  std::string points_path, out_path, image_size, report_dir, simulate_path, save_points, table_points,
      calibration_path;
  LiveSettings live;
  SelfCalibrationOptions options;
  WaveOptions wave;
  WaveCaptureOptions capture_options;
  TableFrameOptions table_options;
  ReportOptions report_options;
  double tilt_deg = 0.0;
  bool no_k2 = false, no_mask = false, table_live = false;
  int table_samples = 60;
  app.add_option("--source", live.source,
                 "capture live from sim[:SCENARIO] (sim:wave), replay:DIR, blobs:FILE, aravis:CAM0,CAM1 or "
                 "v4l2:/dev/videoA,/dev/videoB");
  app.add_option("--config", live.config_file, "fingertrackd configuration for the source's settings");
  app.add_option("--rate", live.rate, "sim and replay sources: 0 = as fast as possible, 1 = real time")
      ->capture_default_str();
  app.add_option("--samples", capture_options.target_samples,
                 "samples to capture (and to simulate with --simulate-points)")
      ->capture_default_str();
  app.add_option("--seconds", capture_options.max_seconds, "stop the capture after this long (0 = no limit)")
      ->capture_default_str();
  app.add_flag("--no-mask", no_mask, "do not learn and mask static reflections during the first second");
  app.add_option("--save-points", save_points, "write the captured samples as a points file (CSV)");
  app.add_option("--record", live.record_path, "record the capture's blobs as an LCM log (replay: --source blobs:FILE)");
  app.add_option("--points", points_path, "calibrate offline from a points file (CSV t_ns,u0,v0,u1,v1, raw pixels)");
  app.add_option("--image-size", image_size, "image size WIDTHxHEIGHT (both cameras; for --points and blobs:)");
  app.add_option("--out", out_path, "calibration file to write (OpenCV YAML)");
  app.add_option("--baseline-m", options.baseline_m, "measured distance between the camera centres, metres");
  app.add_option("--focal-px", options.focal_guess_px, "rough focal length for the initial estimate (default: image width)");
  app.add_option("--principal-sigma-px", options.principal_point_sigma_px,
                 "prior on the principal points: image centre ± this")
      ->capture_default_str();
  app.add_flag("--no-k2", no_k2, "solve radial k1 only (k2 = 0)");
  app.add_option("--report", report_dir, "write report.txt and PNG plots into this directory");
  app.add_option("--table-points", table_points,
                 "ORIGIN.csv,X.csv,Y.csv: points files of the marker resting on the table at the origin, on +x, on +y");
  app.add_flag("--table", table_live, "after the wave, capture the table frame from --source (three prompted spots)");
  app.add_option("--table-samples", table_samples, "samples per table spot with --table")->capture_default_str();
  app.add_option("--marker-height-m", table_options.marker_height_m,
                 "height of the resting marker's centre above the table (a ball's radius)")
      ->capture_default_str();
  app.add_option("--calibration", calibration_path,
                 "existing calibration file: only add the table frame (--table-points) to it");
  app.add_option("--simulate-points", simulate_path, "write a simulated wave through the simulated rig and exit");
  std::string simulate_table;
  app.add_option("--simulate-table", simulate_table,
                 "write PREFIX_origin.csv, PREFIX_x.csv, PREFIX_y.csv: the marker resting on the simulated table at "
                 "the origin, 0.2 m along +x and +y, and exit");
  app.add_option("--noise-px", wave.noise_px, "simulated pixel noise sigma")->capture_default_str();
  app.add_option("--outlier-fraction", wave.outlier_fraction, "simulated share of gross outliers")->capture_default_str();
  app.add_option("--seed", wave.seed, "simulation seed")->capture_default_str();
  app.add_option("--tilt-deg", tilt_deg,
                 "tilt simulated camera 1 about its x axis (the default rig's optical axes meet, which leaves "
                 "the focal lengths undetermined)")
      ->capture_default_str();
  BallOptions balls;
  app.add_option("--glove", balls.glove_path, "glove file: the known link lengths of --glove-capture, the simulated "
                 "glove, the nominal glove of --fit-glove")
      ->capture_default_str();
  app.add_option("--glove-capture", balls.glove_capture,
                 "blobs:FILE: the gloved hand moving in view (its link lengths fix the focal lengths and the scale)");
  app.add_option("--wand-capture", balls.wand_capture, "blobs:FILE: a two-ball wand of --wand-length-m waved in view");
  app.add_option("--wand-length-m", balls.wand_length_m, "distance between the wand's two ball centres, metres");
  double known_distance_sigma_mm = 1000.0 * options.known_distance_sigma_m;
  app.add_option("--known-distance-sigma-mm", known_distance_sigma_mm,
                 "accuracy of the glove's link lengths and the wand's length (one sigma)")
      ->capture_default_str();
  app.add_option("--fit-glove", balls.fit_glove_out,
                 "write the glove file measured from --glove-capture and --pivot-capture with the rig of "
                 "--calibration (nominal glove: --glove)");
  app.add_option("--pivot-capture", balls.pivot_capture,
                 "blobs:FILE: the fingertip held on one table point while the finger tilts, turns and bends");
  app.add_option("--compare", balls.compare_path,
                 "print how far the written calibration is from this one (focal lengths, rotation, baseline)");
  SimulationOutputs simulated;
  app.add_option("--simulate-glove-blobs", simulated.glove, "write a simulated glove capture (blobs: log) of --glove");
  app.add_option("--simulate-wand-blobs", simulated.wand, "write a simulated wand capture (blobs: log), --wand-length-m");
  app.add_option("--simulate-pivot-blobs", simulated.pivot,
                 "write a simulated pivot capture (blobs: log) of --glove, the tip held on (0.05, -0.03, 0) m");
  app.add_option("--simulate-truth", simulated.truth, "write the simulated rig's true calibration file");
  app.add_option("--ball-frames", simulated.ball_frames, "frames of each simulated glove, wand and pivot capture")
      ->capture_default_str();
  double capture_glove_s = 0.0;
  std::string record_glove;
  app.add_option("--capture-glove", capture_glove_s,
                 "after the wave (or with --points: instead of it), capture the gloved hand from --source for this "
                 "many seconds and use it as a glove capture");
  app.add_option("--record-glove", record_glove, "record the --capture-glove frames as a blobs: log");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "fingertrack-calibrate: %s\n", e.what());
    return kExitBadInput;
  }
  std::signal(SIGINT, onSignal);
  std::signal(SIGTERM, onSignal);
  try {
    options.known_distance_sigma_m = known_distance_sigma_mm / 1000.0;
    simulated.points = simulate_path;
    simulated.table = simulate_table;
    if (simulated.any()) {
      wave.samples = capture_options.target_samples;
      simulate(simulated, tiltedCameraRig(sim::makeRig(), 1, tilt_deg), wave, table_options.marker_height_m, balls);
      return 0;
    }
    if (!balls.fit_glove_out.empty()) {
      fitGloveCommand(balls, calibration_path);
      return 0;
    }
    // --points with --source: the wave from the file, the glove live.
    const bool glove_live = capture_glove_s > 0.0;
    if (glove_live && live.source.empty())
      throw InputError("command line", "--capture-glove", formatValue(capture_glove_s), "needs --source");
    const bool wave_from_points = !points_path.empty() && glove_live;
    if (glove_live && parseSourceSpec(live.source).kind == "blobs")
      throw InputError("command line", "--capture-glove", live.source,
                       "captures live; give a recorded glove as --glove-capture blobs:FILE");
    if (wave_from_points && table_live)
      throw InputError("command line", "--table", "", "follows a live wave, not --points (use --table-points)");
    const int sources = (points_path.empty() ? 0 : 1) + (live.source.empty() || wave_from_points ? 0 : 1) +
                        (calibration_path.empty() ? 0 : 1);
    if (sources == 0)
      throw InputError("command line", "--points", "", "is required (or --source, --calibration, --simulate-points)");
    if (sources > 1)
      throw InputError("command line", "--source", live.source, "give one of --points, --source and --calibration");
    if (out_path.empty()) throw InputError("command line", "--out", "", "is required");
    if (table_live && live.source.empty())
      throw InputError("command line", "--table", "", "needs --source (or use --table-points)");
    std::vector<std::string> table_files;
    if (!table_points.empty()) {
      table_files = splitCommas(table_points);
      if (table_files.size() != 3)
        throw InputError("command line", "--table-points", table_points, "must be three files ORIGIN,X,Y");
    }
    if (!calibration_path.empty() && table_files.empty())
      throw InputError("command line", "--table-points", "", "is required with --calibration");
    if (!image_size.empty()) parseImageSize(image_size, options);
    options.solve_k2 = !no_k2;
    throwIfInvalid("command line", options.validate());
    capture_options.learn_mask = !no_mask;
    throwIfInvalid("command line", capture_options.validate());
    throwIfInvalid("command line", table_options.validate());
    throwIfInvalid("command line", report_options.validate());

    if (!calibration_path.empty() && (!balls.glove_capture.empty() || !balls.wand_capture.empty()))
      throw InputError("command line", "--calibration", calibration_path,
                       "takes no --glove-capture or --wand-capture unless with --fit-glove");
    // Read before a live capture, so that a wrong file ends the run before the user waves.
    std::vector<BallCapture> ball_captures = loadBallCaptures(balls);
    const BallLayout live_glove_layout = glove_live ? gloveLayout(loadGlove(balls.glove_path)) : BallLayout{};
    if (!table_files.empty() || table_live)
      if (calibration_path.empty() && options.baseline_m <= 0.0 && ball_captures.empty() && !glove_live)
        throw InputError("command line", "--baseline-m", "",
                         "is required for the table frame (it is placed in metres), or a glove or wand capture");
    Rig rig;
    std::unique_ptr<FrameSource> source;
    std::unique_ptr<WaveCapture> capture;
    std::vector<PointSample> samples;
    std::optional<SelfCalibrationResult> result;
    ReportInput report;
    if (!calibration_path.empty()) {
      rig = loadStereoCalibration(calibration_path);
    } else {
      std::string source_name = points_path;
      if (!points_path.empty()) {
        if (image_size.empty()) throw InputError("command line", "--image-size", "", "is required with --points");
        samples = readPointsFile(points_path);
      } else {
        source_name = live.source;
        const SourceSpec spec = parseSourceSpec(live.source);
        ProgressDisplay progress(options);
        CaptureEnd end;
        if (spec.kind == "blobs") {
          if (image_size.empty()) throw InputError("command line", "--image-size", "", "is required with blobs:");
          capture = std::make_unique<WaveCapture>(options.width_px, options.height_px, capture_options);
          end = captureFromBlobsLog(spec.argument, *capture, progress);
        } else {
          source = openCaptureSource(live);
          std::unique_ptr<BlobsLogWriter> recorder;
          if (!live.record_path.empty()) recorder = std::make_unique<BlobsLogWriter>(live.record_path, "--record");
          capture = std::make_unique<WaveCapture>(0, 0, capture_options);
          std::printf("capturing from %s: keep the marker out of view for a second, then wave it through the "
                      "whole workspace%s\n",
                      live.source.c_str(), isatty(STDIN_FILENO) ? " (Enter stops)" : "");
          end = captureFromSource(*source, *capture, progress, recorder.get());
          options.width_px = capture->widthPx();
          options.height_px = capture->heightPx();
        }
        progress.update(*capture, true);
        std::printf("capture: %s\n", toString(end));
        samples = capture->samples();
        g_stop = false;
      }
      if (glove_live) {
        if (!source) source = openCaptureSource(live);
        ball_captures.push_back(captureBallsLive(*source, live_glove_layout, capture_glove_s,
                                                 capture ? &capture->mask() : nullptr, record_glove));
      }
      if (!save_points.empty()) {
        writePointsFile(save_points, samples);
        std::printf("wrote %zu samples to %s\n", samples.size(), save_points.c_str());
      }
      report.samples = samples;
      report.width_px = options.width_px;
      report.height_px = options.height_px;
      if (capture) {
        report.counts = &capture->counts();
        report.blobs = capture->sampleBlobs();
      }
      try {
        result = selfCalibrate(samples, options, source_name, ball_captures);
      } catch (const InputError& error) {
        if (!report_dir.empty()) {
          report.refusal = error.what();
          writeReport(report_dir, report, report_options);
          std::printf("wrote the report to %s\n", report_dir.c_str());
        }
        throw;
      }
      rig = result->rig;
      report.result = &*result;
      const std::string text = reportText(report, report_options);
      std::fputs(text.c_str(), stdout);
    }

    std::array<Vec3, 3> spots;
    if (table_live) {
      const char* where[3] = {"at the origin", "on the +x axis", "on the +y axis"};
      const char* suffixes[3] = {"_origin", "_x", "_y"};
      for (std::size_t k = 0; k < 3; ++k) {
        waitForEnter(std::string("place the marker on the table ") + where[k] + " and press Enter ");
        WaveCaptureOptions still_options = capture_options;
        still_options.target_samples = table_samples;
        still_options.learn_mask = false;
        still_options.max_seconds = 0.0;
        WaveCapture still(0, 0, still_options);
        still.setMask(capture->mask());
        ProgressDisplay still_progress(options);
        captureFromSource(*source, still, still_progress, nullptr);
        still_progress.update(still, true);
        if (!save_points.empty()) writePointsFile(withSuffix(save_points, suffixes[k]), still.samples());
        spots[k] = restingMarkerPosition(rig, still.samples(), table_options, std::string("table spot ") + where[k]);
      }
    } else if (!table_files.empty()) {
      for (std::size_t k = 0; k < 3; ++k)
        spots[k] = restingMarkerPosition(rig, readPointsFile(table_files[k]), table_options, table_files[k]);
    }
    if (table_live || !table_files.empty()) {
      const Pose3 T_world_cam0 = tableFrame(rig, spots[0], spots[1], spots[2], table_options,
                                            table_live ? "--table" : table_points);
      rig = withWorldFrame(rig, T_world_cam0);
      std::printf("table frame: camera 0 at (%.4f, %.4f, %.4f) m\n", T_world_cam0.translation().x(),
                  T_world_cam0.translation().y(), T_world_cam0.translation().z());
    }
    if (source) source->stop();
    if (result && !report_dir.empty()) {
      // Once the table frame is known, the accuracy map's slice is the table.
      SelfCalibrationResult placed = *result;
      placed.rig = rig;
      report.result = &placed;
      writeReport(report_dir, report, report_options);
      std::printf("wrote the report to %s\n", report_dir.c_str());
    }
    saveStereoCalibration(out_path, rig);
    if (result) noteScaleSource(out_path, *result);
    std::printf("wrote %s\n", out_path.c_str());
    if (!balls.compare_path.empty()) std::fputs(comparisonText(rig, balls.compare_path).c_str(), stdout);
    return 0;
  } catch (const InputError& error) {
    std::fprintf(stderr, "%s\n", error.what());
    return kExitBadInput;
  }
}
