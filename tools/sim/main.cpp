// fingertrack-sim: renders simulated scenarios into replay directories, plays them live through
// the reconstruction pipeline, serves them as GigE Vision cameras, lists the scenarios and compares the simulator's look with real IR frames (docs/simulator.md, docs/realism.md).
#include <chrono>
#include <cstdio>
#include <iostream>
#include <optional>

#include <CLI/CLI.hpp>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/replay_writer.hpp"
#include "fingertrack/sim/simulator.hpp"
#include "live.hpp"
#include "realism.hpp"
#include "serve.hpp"

namespace {

using namespace fingertrack;
using namespace fingertrack::sim;

Simulator makeSimulator(const std::string& scenario, std::optional<int> frames,
                        std::optional<std::uint64_t> seed) {
  ScenarioSpec spec = scenarioByName(scenario);
  if (frames) {
    if (*frames < 1) throw InputError("command line", "--frames", std::to_string(*frames), "must be >= 1");
    spec.frames = *frames;
  }
  if (seed) spec.seed = *seed;
  return Simulator(makeRig(), GloveModel{}, spec);
}

/// Rendering speed and how many frames show every marker in every view.
void printStats(Simulator& simulator) {
  std::vector<Image> images;
  FrameTruth truth;
  int all_visible = 0, grabs = 0;
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < simulator.frameCount(); ++i) {
    simulator.render(i, images, truth);
    all_visible += truth.allVisible() ? 1 : 0;
    grabs += truth.grab ? 1 : 0;
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("%s: %d frames, %d with all markers visible in every view, %d grab frames, "
              "%.3f ms per image\n",
              simulator.spec().name.c_str(), simulator.frameCount(), all_visible, grabs,
              1e3 * seconds / (simulator.frameCount() * simulator.rig().cameraCount()));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"fingertrack-sim: deterministic IR stereo rig simulator with ground truth"};
  app.require_subcommand(1);

  std::string scenario, out_dir, real_dir;
  std::optional<int> frames;
  std::optional<std::uint64_t> seed;
  int first = 0;
  RealismOptions realism;

  CLI::App* render = app.add_subcommand("render", "write a replay directory");
  render->add_option("--scenario", scenario, "scenario name (see `list`)")->required();
  render->add_option("--frames", frames, "number of frames (default: the scenario's)");
  render->add_option("--first", first, "first frame index");
  render->add_option("--out", out_dir, "output directory")->required();
  render->add_option("--seed", seed, "random seed (default: the scenario's)");

  CLI::App* list = app.add_subcommand("list", "list the scenarios");

  CLI::App* stats = app.add_subcommand("stats", "render a scenario in memory; print speed and visibility");
  stats->add_option("--scenario", scenario, "scenario name")->required();
  stats->add_option("--frames", frames, "number of frames");
  stats->add_option("--seed", seed, "random seed");

  CLI::App* real = app.add_subcommand("realism", "compare simulated and real IR frames (Markdown)");
  real->add_option("--real-dir", realism.real_dir, "directory with camera_N/image_M.jpg")->required();
  real->add_option("--frames", realism.sim_frames, "simulated frames to measure");

  LiveOptions live_options;
  CLI::App* live = app.add_subcommand("live", "play a scenario in real time through the reconstruction pipeline");
  live->add_option("--scenario", live_options.scenario, "scenario name (default: chess)");
  live->add_option("--seconds", live_options.seconds, "stop after this many seconds (default: run until Ctrl-C)")
      ->check(CLI::Range(0.0, 1e7));

  ServeOptions serve_options;
  CLI::App* serve = addServeCommand(app, serve_options);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    std::cerr << "fingertrack-sim: " << e.what() << '\n';
    return kExitBadInput;
  }

  try {
    if (*list) {
      for (const std::string& name : scenarioNames()) {
        const ScenarioSpec s = scenarioByName(name);
        std::printf("%-10s %6d frames  %5.0f fps  exposure %.1f ms  reflections %d  glints %d\n",
                    name.c_str(), s.frames, s.fps, s.exposure_s * 1e3, s.static_reflections,
                    s.glints_per_image);
      }
    } else if (*render) {
      Simulator simulator = makeSimulator(scenario, frames, seed);
      const int count = simulator.frameCount() - first;
      writeReplay(out_dir, simulator, first, count);
    } else if (*stats) {
      Simulator simulator = makeSimulator(scenario, frames, seed);
      printStats(simulator);
    } else if (*live) {
      runLive(live_options);
    } else if (*serve) {
      runServe(serve_options);
    } else if (*real) {
      writeRealismReport(realism, std::cout);
    }
  } catch (const InputError& e) {
    std::cerr << "fingertrack-sim: " << e.what() << '\n';
    return kExitBadInput;
  }
  return 0;
}
