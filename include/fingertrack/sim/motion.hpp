#pragma once
// The scripted motion of a scenario: a pure function of (spec, time), deterministic given the
// seed. MotionScript precomputes the segment lists once; sampleMotion() is the one-shot form.
#include <array>
#include <functional>
#include <vector>

#include "fingertrack/model/glove.hpp"
#include "fingertrack/sim/scenario.hpp"

namespace fingertrack::sim {

struct MotionSample {
  ChainPose pose;
  /// Ground-truth grab state (docs/simulator.md, "Grab truth").
  bool grab = false;
};

enum class OcclusionPattern {
  /// One marker lost in each camera, a different marker in each (paper's first pattern).
  kOnePerCamera,
  /// Two markers lost in one camera (paper's second pattern).
  kTwoInOneCamera,
};

struct OcclusionInterval {
  double start_s = 0.0;
  double end_s = 0.0;
  OcclusionPattern pattern = OcclusionPattern::kOnePerCamera;
  /// hidden[camera][marker] for the two cameras of the rig.
  std::array<std::array<bool, kMarkerCount>, 2> hidden{};
};

/// A grab: from the start of the scripted bend to the end of the stretch, [start_s, end_s).
struct GrabInterval {
  double start_s = 0.0;
  double end_s = 0.0;
  /// The scripted gesture: the bend closes the finger in [start_s, bend_end_s], the stretch
  /// opens it in [stretch_start_s, end_s]. Benchmarks date the GRAB at the middle of the bend
  /// and the RELEASE at the middle of the stretch.
  double bend_end_s = 0.0;
  double stretch_start_s = 0.0;

  double grabInstant() const { return 0.5 * (start_s + bend_end_s); }
  double releaseInstant() const { return 0.5 * (stretch_start_s + end_s); }
};

class MotionScript {
 public:
  /// Where the base may go: sweep targets that fail it are drawn again (the wave keeps its
  /// marker in the cameras' common view). Empty = anywhere in the box.
  using Reachable = std::function<bool(const Vec3& p_world)>;

  /// Throws InputError when the spec is invalid.
  explicit MotionScript(const ScenarioSpec& spec, const Reachable& reachable = {});

  MotionSample sample(double t_s) const;
  /// hidden[camera][marker] at time t (all false outside occlusion intervals and for cameras
  /// beyond the second; all but p0 in every camera for a single-marker scenario).
  std::array<bool, kMarkerCount> hidden(int camera, double t_s) const;

  const std::vector<OcclusionInterval>& occlusions() const { return occlusions_; }
  const std::vector<GrabInterval>& grabs() const { return grabs_; }
  const ScenarioSpec& spec() const { return spec_; }

 private:
  struct Segment {
    double start_s, end_s;
    Vec3 from, to;
  };
  struct FlexPhase {
    double bend_start_s, bend_end_s, stretch_start_s, stretch_end_s;
  };
  struct Wave {
    double amplitude, omega, phase;
  };

  void buildDrift();
  void buildSweeps(const Reachable& reachable);
  void buildFlexCycles();
  void buildChess();
  void buildOcclusions();
  void buildTremor();

  Vec3 basePosition(double t_s) const;
  double alphaAt(double t_s) const;
  Mat3 handOrientation(double t_s) const;

  ScenarioSpec spec_;
  std::array<std::vector<Wave>, 3> drift_;
  std::array<std::vector<Wave>, 3> tremor_;
  std::vector<Wave> angle_tremor_;
  std::array<std::vector<Wave>, 3> orientation_waves_;
  std::vector<Wave> alpha_waves_;
  std::vector<Segment> segments_;
  std::vector<FlexPhase> flex_;
  std::vector<OcclusionInterval> occlusions_;
  std::vector<GrabInterval> grabs_;
};

/// One-shot form of MotionScript(spec).sample(t_s); builds the script on every call.
MotionSample sampleMotion(const ScenarioSpec& spec, double t_s);

}  // namespace fingertrack::sim
