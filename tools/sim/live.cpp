#include "live.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <thread>

#include "fingertrack/pipeline/tracker.hpp"
#include "fingertrack/sim/simulator.hpp"

namespace fingertrack::sim {

void runLive(const LiveOptions& options) {
  using Clock = std::chrono::steady_clock;
  const GloveModel glove;
  Simulator simulator(makeRig(), glove, scenarioByName(options.scenario));
  Tracker tracker(simulator.rig(), glove);
  const double fps = simulator.spec().fps;
  const bool terminal = isatty(STDOUT_FILENO) != 0;
  const auto report_period = std::chrono::milliseconds(terminal ? 100 : 1000);

  std::printf("fingertrack-sim live: scenario %s at %.0f fps, %dx%d, %d cameras (Ctrl-C stops)\n",
              simulator.spec().name.c_str(), fps, simulator.rig().camera(0).model.width(),
              simulator.rig().camera(0).model.height(), simulator.rig().cameraCount());
  std::vector<Image> images;
  std::vector<ImageView> views;
  FrameTruth truth;
  const auto start = Clock::now();
  auto next_report = start;
  long frames_done = 0, grabs = 0, releases = 0;
  for (long frame = 0;; ++frame) {
    const double frame_time_s = static_cast<double>(frame) / fps;
    if (options.seconds > 0 && frame_time_s >= options.seconds) break;
    std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(
                                              std::chrono::duration<double>(frame_time_s)));
    // The script repeats; the clock does not, so the tracker sees one continuous run.
    const int index = static_cast<int>(frame % simulator.frameCount());
    simulator.render(index, images, truth);
    views.clear();
    for (const Image& image : images) views.push_back(image.view());
    const auto work_start = Clock::now();
    const TimeNs t_ns = static_cast<TimeNs>(frame_time_s * 1e9);
    const TrackStep& step = tracker.process(t_ns, views);
    const double work_ms =
        std::chrono::duration<double, std::milli>(Clock::now() - work_start).count();
    ++frames_done;
    grabs += step.grab.event.type == GrabEventType::kGrab ? 1 : 0;
    releases += step.grab.event.type == GrabEventType::kRelease ? 1 : 0;

    if (Clock::now() < next_report) continue;
    next_report += report_period;
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    const FilterOutput& out = step.filter;
    char tip[112] = "no pose";
    if (out.state != TrackingState::kLost) {
      const Vec3 p = out.tip.translation();
      std::snprintf(tip, sizeof tip, "tip (%+7.1f %+7.1f %+7.1f) mm, error %.2f mm", 1e3 * p.x(),
                    1e3 * p.y(), 1e3 * p.z(),
                    1e3 * (p - truth.T_world_tip.translation()).norm());
    }
    std::printf("%s%6.1f s  %4.0f fps  %-10s %s  markers %d/4  %s %3.0f %%  grabs %ld  "
                "releases %ld  %.2f ms%s",
                terminal ? "\r" : "", elapsed, static_cast<double>(frames_done) / elapsed,
                toString(out.state), tip, step.reconstruction.chain.foundCount(),
                step.grab.grabbing ? "GRAB" : "open", 100.0 * step.grab.strength, grabs, releases,
                work_ms, terminal ? "   " : "\n");
    std::fflush(stdout);
  }
  std::printf("\n");
}

}  // namespace fingertrack::sim
