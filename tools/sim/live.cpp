#include "live.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <thread>

#include "fingertrack/pipeline/reconstruction.hpp"
#include "fingertrack/sim/simulator.hpp"

namespace fingertrack::sim {

void runLive(const LiveOptions& options) {
  using Clock = std::chrono::steady_clock;
  const GloveModel glove;
  Simulator simulator(makeRig(), glove, scenarioByName(options.scenario));
  Reconstructor reconstructor(simulator.rig(), glove);
  const double fps = simulator.spec().fps;
  const bool terminal = isatty(STDOUT_FILENO) != 0;
  const auto report_period = std::chrono::milliseconds(terminal ? 100 : 1000);

  std::printf("fingertrack-sim live: scenario %s at %.0f fps, %dx%d, %d cameras (Ctrl-C stops)\n",
              simulator.spec().name.c_str(), fps, simulator.rig().camera(0).model.width(),
              simulator.rig().camera(0).model.height(), simulator.rig().cameraCount());
  std::vector<Image> images;
  std::vector<ImageView> views;
  FrameTruth truth;
  Reconstruction result;
  const auto start = Clock::now();
  auto next_report = start;
  long full_chains = 0, frames_done = 0;
  for (long frame = 0;; ++frame) {
    const double frame_time_s = static_cast<double>(frame) / fps;
    if (options.seconds > 0 && frame_time_s >= options.seconds) break;
    const auto due = start + std::chrono::duration_cast<Clock::duration>(
                                 std::chrono::duration<double>(frame_time_s));
    std::this_thread::sleep_until(due);
    simulator.render(static_cast<int>(frame % simulator.frameCount()), images, truth);
    views.clear();
    for (const Image& image : images) views.push_back(image.view());
    reconstructor.process(views, std::nullopt, result);
    ++frames_done;
    full_chains += result.chain.full() ? 1 : 0;

    if (Clock::now() < next_report) continue;
    next_report += report_period;
    const StageTimes& t = result.times;
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    char tip[96] = "chain not identified";
    if (result.chain.found(3)) {
      const Vec3& p3 = result.chain.positions[3];
      std::snprintf(tip, sizeof tip, "p3 (%+7.1f %+7.1f %+7.1f) mm, error %.2f mm", 1e3 * p3.x(),
                    1e3 * p3.y(), 1e3 * p3.z(), 1e3 * (p3 - truth.markers[3]).norm());
    }
    std::printf("%s%6.1f s  %5.0f fps  blobs %zu/%zu  candidates %2zu  markers %d/4  %s  "
                "reconstruct %.2f ms  full chains %.1f %%%s",
                terminal ? "\r" : "", elapsed, static_cast<double>(frames_done) / elapsed, result.blobs[0].size(),
                result.blobs[1].size(), result.candidates.size(), result.chain.foundCount(), tip,
                (t.segment_us + t.candidates_us + t.match_us) / 1e3,
                100.0 * static_cast<double>(full_chains) / static_cast<double>(frames_done),
                terminal ? "   " : "\n");
    std::fflush(stdout);
  }
  std::printf("\n");
}

}  // namespace fingertrack::sim
