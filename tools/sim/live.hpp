#pragma once
#include <string>

namespace fingertrack::sim {

struct LiveOptions {
  std::string scenario = "chess";
  /// 0: run until interrupted.
  double seconds = 0.0;
};

/// Plays a scenario in real time through the reconstruction pipeline and prints a live status
/// line: what a user sees of the tracker before the daemon exists.
void runLive(const LiveOptions& options);

}  // namespace fingertrack::sim
