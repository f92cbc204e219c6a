#include "fingertrack/sources/sim_source.hpp"

#include <chrono>
#include <cmath>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/simulator.hpp"

namespace fingertrack {

Violations SimSourceOptions::validate() const {
  Checks checks;
  checks.require(!scenario.empty(), "scenario", scenario, "must name a scenario");
  checks.inRange("fps_hz", fps_hz, 0.0, 10000.0);
  checks.inRange("rate", rate, 0.0, 1000.0);
  checks.atLeast("max_frames", static_cast<double>(max_frames), 0.0);
  // A ring longer than a minute at 120 fps would hold gigabytes of frames.
  checks.inRange("prerender_frames", prerender_frames, 0, 7200);
  return checks.take();
}

SimSource::SimSource(SimSourceOptions options)
    : FrameSetSource("sim", sim::makeRig().cameraCount(), options.rate),
      options_(std::move(options)),
      truth_storage_(std::make_unique<sim::FrameTruth>()),
      truth_(*truth_storage_) {
  throwIfInvalid("--source sim", options_.validate(), "sim.");
  sim::ScenarioSpec spec = sim::scenarioByName(options_.scenario);
  if (options_.fps_hz > 0.0) spec.fps = options_.fps_hz;
  if (options_.seed != 0) spec.seed = options_.seed;
  simulator_ = std::make_unique<sim::Simulator>(sim::makeRig(), GloveModel{}, spec);
}

SimSource::~SimSource() = default;

void SimSource::start() {
  FrameSetSource::start();
  ring_.resize(static_cast<std::size_t>(options_.prerender_frames));
  for (std::size_t i = 0; i < ring_.size(); ++i)
    simulator_->render(static_cast<int>(i % static_cast<std::size_t>(simulator_->frameCount())),
                       ring_[i], truth_);
  // Sim time 0 is now: utime then reads as the wall clock of each set's due time.
  wall_offset_ns_ = std::chrono::duration_cast<std::chrono::nanoseconds>(
                        std::chrono::system_clock::now().time_since_epoch())
                        .count();
}

bool SimSource::loadNextSet(std::vector<const Image*>& images, SetInfo& info) noexcept {
  if (options_.max_frames > 0 && next_ >= options_.max_frames) return false;
  const std::int64_t frame = next_++;
  info.sequence = frame;
  info.t_ns = std::llround(static_cast<double>(frame) * 1e9 / simulator_->spec().fps);
  const std::vector<Image>* set = nullptr;
  if (!ring_.empty()) {
    set = &ring_[static_cast<std::size_t>(frame % static_cast<std::int64_t>(ring_.size()))];
  } else {
    // The script repeats; the clock does not.
    simulator_->render(static_cast<int>(frame % simulator_->frameCount()), rendered_, truth_);
    set = &rendered_;
  }
  for (std::size_t c = 0; c < images.size(); ++c) images[c] = &(*set)[c];
  return true;
}

}  // namespace fingertrack
