// fingertrack-calibrate: stereo self-calibration from one waved marker (docs/calibration.md).
// Offline from a points file, or writes a simulated points file to try it.
#include <cstdio>
#include <fstream>

#include <CLI/CLI.hpp>

#include "fingertrack/calibration/self_calibration.hpp"
#include "fingertrack/calibration/wave_simulation.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/sim_rig.hpp"

namespace {

using namespace fingertrack;
using namespace fingertrack::calibration;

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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"fingertrack-calibrate: stereo self-calibration by waving a single marker"};
  std::string points_path, out_path, image_size, report_path, simulate_path;
  SelfCalibrationOptions options;
  WaveOptions wave;
  double tilt_deg = 0.0;
  app.add_option("--points", points_path, "points file (CSV t_ns,u0,v0,u1,v1, raw pixels)");
  app.add_option("--image-size", image_size, "image size WIDTHxHEIGHT (both cameras)");
  app.add_option("--out", out_path, "calibration file to write (OpenCV YAML)");
  app.add_option("--baseline-m", options.baseline_m, "measured distance between the camera centres, metres");
  app.add_option("--focal-px", options.focal_guess_px, "rough focal length for the initial estimate (default: image width)");
  app.add_option("--principal-sigma-px", options.principal_point_sigma_px,
                 "prior on the principal points: image centre ± this")
      ->capture_default_str();
  bool no_k2 = false;
  app.add_flag("--no-k2", no_k2, "solve radial k1 only (k2 = 0)");
  app.add_option("--report", report_path, "also write the report to this file");
  app.add_option("--simulate-points", simulate_path, "write a simulated wave through the simulated rig and exit");
  app.add_option("--samples", wave.samples, "simulated samples")->capture_default_str();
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
  try {
    if (!simulate_path.empty()) {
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
    if (points_path.empty()) throw InputError("command line", "--points", "", "is required (or --simulate-points)");
    if (image_size.empty()) throw InputError("command line", "--image-size", "", "is required with --points");
    if (out_path.empty()) throw InputError("command line", "--out", "", "is required with --points");
    parseImageSize(image_size, options);
    options.solve_k2 = !no_k2;
    throwIfInvalid("command line", options.validate());
    const std::vector<PointSample> samples = readPointsFile(points_path);
    const SelfCalibrationResult result = selfCalibrate(samples, options, points_path);
    saveStereoCalibration(out_path, result.rig);
    const std::string report = formatReport(result);
    std::fputs(report.c_str(), stdout);
    if (!report_path.empty()) {
      std::ofstream file(report_path);
      file << report;
      if (!file) throw InputError(report_path, "", "", "cannot be written");
    }
    std::printf("wrote %s\n", out_path.c_str());
    return 0;
  } catch (const InputError& error) {
    std::fprintf(stderr, "%s\n", error.what());
    return kExitBadInput;
  }
}
