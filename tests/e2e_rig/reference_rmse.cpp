// The in-process figure the end-to-end test holds the daemon to: the tracker on the very frames
// the virtual rig served (same scenario, size, frame period and seed, through VirtualRig's own
// simulator), frames FIRST..LAST at their sim times, with the calibration and glove files the
// daemon read, given the frames the daemon tracked (INDICES: served frame numbers, one a line,
// ascending) at their sim times, so that frames lost on the way are lost here too. Prints
// "tip_rmse_mm R tracking N frames M" over the TRACKING steps.
//   e2e_rig_reference SCENARIO WIDTH HEIGHT FPS CALIBRATION GLOVE INDICES
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/pipeline/tracker.hpp"
#include "fingertrack/rig/virtual_rig.hpp"
#include "fingertrack/sim/simulator.hpp"

int main(int argc, char** argv) {
  using namespace fingertrack;
  if (argc != 8) {
    std::fprintf(stderr, "usage: e2e_rig_reference SCENARIO WIDTH HEIGHT FPS CALIBRATION GLOVE INDICES\n");
    return 2;
  }
  try {
    VirtualRigOptions options;
    options.scenario = argv[1];
    options.width_px = std::atoi(argv[2]);
    options.height_px = std::atoi(argv[3]);
    options.fps_hz = std::atof(argv[4]);
    const VirtualRig rig(options);
    sim::Simulator simulator(rig.rig(), rig.glove(), rig.simulator().spec());
    Tracker tracker(loadStereoCalibration(argv[5]), loadGlove(argv[6]));
    std::ifstream indices(argv[7]);
    if (!indices) throw InputError(argv[7], "", "", "cannot be read");
    std::vector<Image> images;
    std::vector<ImageView> views;
    sim::FrameTruth truth;
    double error_sq = 0.0;
    long tracking = 0, frames = 0;
    for (long k = 0; indices >> k; ++frames) {
      simulator.render(static_cast<int>(k % simulator.frameCount()), images, truth);
      views.clear();
      for (const Image& image : images) views.push_back(image.view());
      const TrackStep& step = tracker.process(k * rig.periodNs(), views);
      if (step.filter.state != TrackingState::kTracking) continue;
      error_sq += (step.filter.tip.translation() - truth.T_world_tip.translation()).squaredNorm();
      ++tracking;
    }
    std::printf("tip_rmse_mm %.6f tracking %ld frames %ld\n",
                tracking > 0 ? 1e3 * std::sqrt(error_sq / static_cast<double>(tracking)) : -1.0, tracking, frames);
  } catch (const InputError& e) {
    std::fprintf(stderr, "e2e_rig_reference: %s\n", e.what());
    return 2;
  }
  return 0;
}
