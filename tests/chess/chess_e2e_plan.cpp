// The chess scenario's script as the end-to-end test expects fingertrack-chess to see it
// (chess_e2e_run.sh):
//   chess_e2e_plan frames K   the number of frames that plays the first K moves and stops
//                             halfway between the K-th release and the next grab;
//   chess_e2e_plan moves N    the moves completed within the first N frames, one a line, from
//                             the scenario's move list and its timeline (exit 1 when a release
//                             is in progress at the end, which would make the answer a guess).
#include <cstdio>
#include <cstdlib>
#include <string>

#include "fingertrack/sim/motion.hpp"
#include "fingertrack/sim/scenario.hpp"

int main(int argc, char** argv) {
  using namespace fingertrack::sim;
  if (argc != 3 || (std::string(argv[1]) != "frames" && std::string(argv[1]) != "moves")) {
    std::fprintf(stderr, "usage: chess_e2e_plan frames K | moves N\n");
    return 2;
  }
  const ScenarioSpec spec = scenarioByName("chess");
  const MotionScript script(spec);
  const std::vector<ChessMove> moves = chessMoves(spec);
  const auto& grabs = script.grabs();
  const long count = std::strtol(argv[2], nullptr, 10);
  if (std::string(argv[1]) == "frames") {
    if (count < 1 || static_cast<size_t>(count) >= grabs.size()) {
      std::fprintf(stderr, "chess_e2e_plan: K must be in [1, %zu)\n", grabs.size());
      return 2;
    }
    const auto k = static_cast<size_t>(count);
    std::printf("%ld\n", static_cast<long>(spec.fps * 0.5 * (grabs[k - 1].end_s + grabs[k].start_s)));
    return 0;
  }
  // The detector fires the RELEASE within its dwell of the flexion crossing the release
  // threshold, inside the stretch; 0.2 s after the stretch ends it has certainly fired.
  constexpr double kReleaseMargin_s = 0.2;
  const double last_frame_s = static_cast<double>(count - 1) / spec.fps;
  for (size_t i = 0; i < grabs.size(); ++i) {
    if (grabs[i].end_s + kReleaseMargin_s <= last_frame_s) {
      std::printf("%s\n", moves[i % moves.size()].uci.c_str());
    } else if (grabs[i].stretch_start_s < last_frame_s) {
      std::fprintf(stderr, "chess_e2e_plan: %ld frames end during the release of move %zu\n", count, i + 1);
      return 1;
    }
  }
  return 0;
}
