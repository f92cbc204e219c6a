#pragma once
// `fingertrack-sim serve`: the virtual GigE Vision stereo rig (docs/virtual_rig.md).
#include <string>

#include <CLI/CLI.hpp>

#include "fingertrack/rig/virtual_rig.hpp"

namespace fingertrack::sim {

struct ServeOptions {
  VirtualRigOptions rig;
  std::string trigger = "free";
  /// "WxH"; overrides width and height when given.
  std::string resolution;
  /// calibration.yaml, glove.yaml and fingertrackd.yaml go here; truth.csv too unless --truth.
  std::string out_dir = ".";
  std::string truth_file;
  /// 0: until SIGINT or SIGTERM.
  double seconds = 0.0;
};

/// Registers the subcommand's options on `app`.
CLI::App* addServeCommand(CLI::App& app, ServeOptions& options);
/// Serves until the time is up or a signal comes; InputError for bad options.
void runServe(ServeOptions options);

}  // namespace fingertrack::sim
