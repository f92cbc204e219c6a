// fingertrack-calibrate: stereo self-calibration from one waved marker (docs/calibration.md).
// Live from any source the daemon opens, offline from a points file or a blobs: log, or writes
// a simulated points file to try it; optionally places the table frame and writes a report.
#include <lcm/eventlog.h>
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

#include "fingertrack/calibration/capture.hpp"
#include "fingertrack/calibration/report.hpp"
#include "fingertrack/calibration/self_calibration.hpp"
#include "fingertrack/calibration/table_frame.hpp"
#include "fingertrack/calibration/wave_simulation.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/daemon/daemon.hpp"
#include "fingertrack/publish/lcm_publisher.hpp"
#include "fingertrack/publish/messages.hpp"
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

/// --record: the kept capture's blobs as the daemon records them (blobs:FILE replays them).
class BlobsRecorder {
 public:
  explicit BlobsRecorder(const std::string& path) {
    const std::filesystem::path parent = std::filesystem::absolute(path).parent_path();
    if (!std::filesystem::is_directory(parent))
      throw InputError("command line", "--record", path, "its directory " + parent.string() + " does not exist");
    LcmPublisherOptions options;
    options.url = "file://" + path + "?mode=w";
    options.threaded = false;
    publisher_ = std::make_unique<LcmPublisher>(options);
  }
  void record(const WaveCapture& capture, TimeNs t_ns, TimeNs wall_offset_ns, std::span<const std::int64_t> sequences) {
    toBlobs(FrameMetadata{t_ns, wall_offset_ns, sequences[0]}, capture.lastBlobs(), sequences, message_);
    publisher_->publish(kBlobsChannel, message_);
  }
  ~BlobsRecorder() { publisher_->flush(); }

 private:
  std::unique_ptr<LcmPublisher> publisher_;
  blobs_t message_{};
};

/// --source blobs:FILE: the recorded (already masked) blobs go through the same selection.
CaptureEnd captureFromBlobsLog(const std::string& path, WaveCapture& capture, ProgressDisplay& progress) {
  lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "r");
  if (log == nullptr) throw InputError("--source", "source.spec", "blobs:" + path, "cannot be read as an LCM log");
  blobs_t message{};
  std::vector<std::vector<Blob>> blobs(2);
  CaptureEnd end = CaptureEnd::kEndOfData;
  while (true) {
    if (g_stop) {
      end = CaptureEnd::kStopped;
      break;
    }
    if (capture.targetReached() || capture.timeUp()) {
      end = capture.targetReached() ? CaptureEnd::kTarget : CaptureEnd::kTimeUp;
      break;
    }
    lcm_eventlog_event_t* event = lcm_eventlog_read_next_event(log);
    if (event == nullptr) break;
    if (std::string_view(event->channel, static_cast<std::size_t>(event->channellen)) == kBlobsChannel &&
        message.decode(event->data, 0, static_cast<int>(event->datalen)) > 0) {
      fromBlobs(message, blobs);
      if (blobs.size() == 2) capture.addBlobs(message.t_ns, blobs);
      progress.update(capture);
    }
    lcm_eventlog_free_event(event);
  }
  lcm_eventlog_destroy(log);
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
                             BlobsRecorder* recorder) {
  return runCapture(source, capture, g_stop, [&](const WaveCapture& c, TimeNs t_ns, std::span<const std::int64_t> sequences) {
    if (recorder && !c.learningMask()) recorder->record(c, t_ns, source.wallOffsetNs(), sequences);
    if (enterPressed()) g_stop = true;
    progress.update(c);
  });
}

std::string withSuffix(const std::string& path, const std::string& suffix) {
  const std::filesystem::path p(path);
  return (p.parent_path() / (p.stem().string() + suffix + p.extension().string())).string();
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
    if (!simulate_table.empty()) {
      const Rig rig = tiltedCameraRig(sim::makeRig(), 1, tilt_deg);
      const std::array<Vec3, 3> spots{Vec3(0, 0, table_options.marker_height_m), Vec3(0.2, 0, table_options.marker_height_m),
                                      Vec3(0, 0.2, table_options.marker_height_m)};
      const char* suffixes[3] = {"_origin.csv", "_x.csv", "_y.csv"};
      for (std::size_t k = 0; k < 3; ++k) {
        WaveOptions resting = wave;
        resting.samples = 60;
        resting.outlier_fraction = 0.0;
        // The marker lies still: only a millimetre of jitter around its spot.
        resting.box_min = spots[k] - Vec3::Constant(0.0005);
        resting.box_max = spots[k] + Vec3::Constant(0.0005);
        resting.seed = wave.seed + k;
        writePointsFile(simulate_table + suffixes[k], simulateWave(rig, resting).samples);
      }
      const Vec3 centre = rig.camera(0).T_world_cam.translation();
      std::printf("wrote %s_origin.csv, _x.csv, _y.csv; truth: camera 0 at (%.4f, %.4f, %.4f) m, baseline %.4f m\n",
                  simulate_table.c_str(), centre.x(), centre.y(), centre.z(),
                  rig.relativePose(0, 1).translation().norm());
      return 0;
    }
    if (!simulate_path.empty()) {
      wave.samples = capture_options.target_samples;
      const Rig rig = tiltedCameraRig(sim::makeRig(), 1, tilt_deg);
      const SimulatedWave simulated = simulateWave(rig, wave);
      writePointsFile(simulate_path, simulated.samples);
      std::printf("wrote %zu samples to %s (image size %dx%d)\n", simulated.samples.size(), simulate_path.c_str(),
                  rig.camera(0).model.width(), rig.camera(0).model.height());
      if (tilt_deg == 0.0)
        std::printf("the default rig's optical axes meet, so its focal lengths are undetermined and the "
                    "calibration refuses it; --tilt-deg 20 gives a capture it accepts\n");
      return 0;
    }
    const int sources = (points_path.empty() ? 0 : 1) + (live.source.empty() ? 0 : 1) + (calibration_path.empty() ? 0 : 1);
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
    if (!table_files.empty() || table_live)
      if (calibration_path.empty() && options.baseline_m <= 0.0)
        throw InputError("command line", "--baseline-m", "", "is required for the table frame (it is placed in metres)");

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
          std::unique_ptr<BlobsRecorder> recorder;
          if (!live.record_path.empty()) recorder = std::make_unique<BlobsRecorder>(live.record_path);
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
        result = selfCalibrate(samples, options, source_name);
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
    std::printf("wrote %s\n", out_path.c_str());
    return 0;
  } catch (const InputError& error) {
    std::fprintf(stderr, "%s\n", error.what());
    return kExitBadInput;
  }
}
