// fingertrackd: the tracking service (docs/fingertrackd.md). Reads the config, applies the
// command-line overrides, validates everything, logs the effective configuration, then runs the
// pipeline until SIGINT/SIGTERM or the end of offline data.
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <sstream>

#include <map>
#include <optional>

#include <CLI/CLI.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "fingertrack/aravis/aravis_source.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/daemon/daemon.hpp"

namespace {

std::atomic<bool> g_stop{false};
std::atomic<bool> g_learn_mask{false};

extern "C" void onSignal(int) { g_stop.store(true); }
extern "C" void onMaskRequest(int) { g_learn_mask.store(true); }

void installSignalHandlers() {
  struct sigaction action {};
  action.sa_handler = onSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  struct sigaction mask_action {};
  mask_action.sa_handler = onMaskRequest;
  sigemptyset(&mask_action.sa_mask);
  sigaction(SIGUSR1, &mask_action, nullptr);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace fingertrack;
  CLI::App app{"fingertrackd: optical finger tracking, published over LCM"};
  std::string config_file, source, calibration, glove, lcm_url, record;
  std::optional<double> rate, seconds;
  bool print_config = false, quiet = false, list_cameras = false;
  app.add_option("--config", config_file, "YAML configuration (config/fingertrackd.yaml)");
  app.add_option("--source", source, "sim | replay:DIR | blobs:FILE | aravis:CAM0,CAM1 | v4l2:/dev/videoA,/dev/videoB");
  app.add_option("--calibration", calibration, "stereo calibration file");
  app.add_option("--glove", glove, "glove file");
  app.add_option("--lcm-url", lcm_url, "LCM URL, e.g. udpm://239.255.76.67:7667?ttl=0 or file://out.lcmlog?mode=w");
  app.add_option("--record", record, "write an LCM log of the blobs of every frame set and the outputs");
  app.add_option("--rate", rate, "offline sources: 0 = as fast as possible, 1 = real time");
  app.add_option("--seconds", seconds, "stop after this many seconds (0 = never)");
  app.add_flag("--print-config", print_config, "print the effective configuration and exit");
  app.add_flag("--quiet", quiet, "no live status line");
  app.add_flag("--list-cameras", list_cameras,
               "list the GigE Vision / USB3 Vision cameras Aravis finds (names for --source aravis:)");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "fingertrackd: %s\n", e.what());
    return kExitBadInput;
  }
  spdlog::set_default_logger(spdlog::stderr_color_mt("fingertrackd"));
  // Errors reach the user as fingertrackd's own one-line messages, not OpenCV's log.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);

  if (list_cameras) {
    for (const AravisDeviceInfo& camera : discoverAravisDevices())
      std::printf("serial %s  id %s  address %s  %s %s (%s)\n", camera.serial_number.c_str(),
                  camera.device_id.c_str(), camera.address.c_str(), camera.vendor.c_str(),
                  camera.model.c_str(), camera.protocol.c_str());
    return 0;
  }
  try {
    DaemonConfig config = config_file.empty() ? DaemonConfig{} : loadDaemonConfig(config_file);
    // A bad value given on the command line is reported against its option, not the file.
    std::map<std::string, std::string> option_of_key;
    auto override = [&](const std::string& option, const std::string& key, auto& field,
                        const auto& value) {
      field = value;
      option_of_key[key] = option;
    };
    if (!source.empty()) override("--source", "source.spec", config.source, source);
    if (!calibration.empty())
      override("--calibration", "rig.calibration_file", config.calibration_file, calibration);
    if (!glove.empty()) override("--glove", "glove.file", config.glove_file, glove);
    if (!lcm_url.empty()) override("--lcm-url", "lcm.url", config.lcm_url, lcm_url);
    if (!record.empty()) override("--record", "pipeline.record_file", config.record_file, record);
    if (rate) {
      override("--rate", "source.sim.rate", config.sim.rate, *rate);
      override("--rate", "source.replay.rate", config.replay_rate, *rate);
    }
    if (seconds) override("--seconds", "pipeline.run_seconds", config.run_seconds, *seconds);
    const Violations violations = config.validate();
    if (!violations.empty()) {
      const auto option = option_of_key.find(violations.front().key);
      throwIfInvalid(option != option_of_key.end() ? option->second
                                                   : config_file.empty() ? "defaults" : config_file,
                     violations);
    }
    if (print_config) {
      std::cout << effectiveConfigYaml(config);
      return 0;
    }
    // Everything is loaded and opened before anything is logged: bad input stays one line.
    Daemon daemon(config);
    spdlog::info("effective configuration:");
    std::istringstream lines(effectiveConfigYaml(config));
    for (std::string line; std::getline(lines, line);)
      if (line.find_first_of("%-#") != line.find_first_not_of(' ')) spdlog::info("  {}", line);
    spdlog::info("source {}; publishing to {}", daemon.describeSource(), config.lcm_url);
    daemon.watchMaskRequests(g_learn_mask);
    installSignalHandlers();
    const bool live_status = !quiet && isatty(STDOUT_FILENO) != 0;
    const DaemonExit exit = daemon.run(g_stop, live_status);
    spdlog::info("stopped: {}", exit == DaemonExit::kStopped ? "clean" : "every camera was lost");
    return static_cast<int>(exit);
  } catch (const InputError& e) {
    std::fprintf(stderr, "fingertrackd: %s\n", e.what());
    return kExitBadInput;
  }
}
