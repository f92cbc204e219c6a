#pragma once
// `--source sim`: the simulated rig (docs/simulator.md) as a frame source. The scenario's script
// repeats endlessly while the clock runs on, so the tracker sees one continuous run. With
// prerender_frames > 0 a ring of frames is rendered at start and replayed, so rendering does not
// compete with tracking (the latency benchmark); otherwise each set is rendered when due.
#include <memory>
#include <string>

#include "fingertrack/core/validation.hpp"
#include "fingertrack/sources/frame_set_source.hpp"

namespace fingertrack {

namespace sim {
class Simulator;
struct FrameTruth;
}

struct SimSourceOptions {
  /// A scenario of `fingertrack-sim list`; chess is the endless demo motion.
  std::string scenario = "chess";
  /// Frame rate, overriding the scenario's; 0 keeps the scenario's.
  double fps_hz = 0.0;
  /// 0 = as fast as possible, 1 = real time.
  double rate = 1.0;
  /// Stop after this many frame sets (the daemon then exits 0); 0 = endless.
  std::int64_t max_frames = 0;
  /// Render this many sets at start and loop over them; 0 = render each set when due.
  int prerender_frames = 0;
  /// 0 keeps the scenario's own seed.
  std::uint64_t seed = 0;

  Violations validate() const;
};

class SimSource final : public FrameSetSource {
 public:
  /// Throws InputError for invalid options or an unknown scenario.
  explicit SimSource(SimSourceOptions options);
  ~SimSource() override;

  TimeNs wallOffsetNs() const override { return wall_offset_ns_; }
  void start() override;

  const sim::Simulator& simulator() const { return *simulator_; }

 protected:
  bool loadNextSet(std::vector<const Image*>& images, SetInfo& info) noexcept override;

 private:
  SimSourceOptions options_;
  std::unique_ptr<sim::Simulator> simulator_;
  std::vector<std::vector<Image>> ring_;
  std::vector<Image> rendered_;
  std::unique_ptr<sim::FrameTruth> truth_storage_;
  sim::FrameTruth& truth_;
  std::int64_t next_ = 0;
  TimeNs wall_offset_ns_ = 0;
};

}  // namespace fingertrack
