#pragma once
// Scenario specifications: what the simulated hand does, what clutter the cameras see and which
// markers are hidden when. docs/simulator.md describes every scenario.
#include <cstdint>
#include <string>
#include <vector>

#include "fingertrack/core/types.hpp"
#include "fingertrack/core/validation.hpp"

namespace fingertrack::sim {

enum class MotionKind {
  /// Hand held still (tremor only).
  kStill,
  /// Smooth drift: sums of slow sinusoids, RMS speed `drift_speed`.
  kDrift,
  /// Minimum-jerk sweeps between targets, peak speed and acceleration bounded.
  kSweeps,
  /// Slow drift plus flexion cycles (bend, hold, stretch, rest).
  kFlexCycles,
  /// Chess moves: reach, bend to grab, drag, release.
  kChess,
};

/// Scripted occlusion: alternating fully visible and occluded intervals.
struct OcclusionSettings {
  bool enabled = false;
  double visible_min_s = 0.6;
  double visible_max_s = 1.2;
  double occluded_min_s = 0.15;
  double occluded_max_s = 0.5;

  Violations validate() const;
};

struct ScenarioSpec {
  std::string name;
  double fps = 120.0;
  double exposure_s = 0.001;
  int frames = 6000;
  std::uint64_t seed = 1;

  MotionKind motion = MotionKind::kStill;
  /// Hand base (p0) position around which the motion happens, world metres.
  Vec3 hand_centre{-0.06, 0.0, 0.17};
  /// Half-extent of the box the base moves in (x, y, z), metres.
  Vec3 motion_half_extent{0.18, 0.18, 0.06};
  /// Hand orientation: yaw about world z, pitch (positive tips the finger down), roll about the
  /// finger axis; and the amplitude of their slow variation.
  double yaw_deg = 0.0;
  double pitch_deg = 15.0;
  double roll_deg = 0.0;
  double orientation_variation_deg = 0.0;

  /// kDrift / kFlexCycles: RMS speed of the base, m/s.
  double drift_speed = 0.0;
  /// kSweeps: peak speed (m/s), peak acceleration (m/s²) and length (m) of one sweep.
  double sweep_peak_speed = 1.5;
  double sweep_peak_accel = 20.0;
  double sweep_length = 0.2;
  /// kSweeps: aim anywhere in the box (uniformly) instead of sweep_length away.
  bool sweep_anywhere = false;
  /// kSweeps: weight of the vertical component of a sweep's random direction (1 = isotropic).
  double sweep_vertical_weight = 0.3;

  /// Flexion: α at rest and its slow variation; β = beta_ratio · α.
  double alpha_rest_deg = 30.0;
  double alpha_variation_deg = 0.0;
  double beta_ratio = 2.0 / 3.0;
  /// kFlexCycles / kChess: α reached when bending; bend and stretch durations; hold at full
  /// bend; rest between cycles (randomised ±30 %).
  double alpha_bent_deg = 90.0;
  double bend_duration_s = 0.35;
  double hold_duration_s = 0.5;
  double rest_duration_s = 1.0;
  /// α above which a grab detector should report a grab; scenarios with flex_grabs = false keep
  /// α at least 10° below it.
  double grab_threshold_deg = 55.0;
  /// Whether the flexion cycles count as grabs (false for `nograb`).
  bool flex_grabs = true;

  /// Physiological tremor: three sinusoids per axis with frequencies in [min, max] Hz and this
  /// total RMS amplitude per axis, metres.
  double tremor_min_hz = 8.0;
  double tremor_max_hz = 12.0;
  double tremor_rms = 0.00015;

  /// Specular points fixed in the workspace (they triangulate like markers).
  int static_reflections = 0;
  /// Transient 2-D glints per image, new positions every frame.
  int glints_per_image = 0;

  OcclusionSettings occlusion;

  /// Only marker p0 is drawn (the others are hidden in every camera): a single reflective ball
  /// waved through the workspace, as for the stereo self-calibration (docs/calibration.md).
  bool single_marker = false;
  /// kSweeps: sweep targets must project into every camera at least this far inside the image
  /// (the share of the image size) and lie this high above the table; negative = no check.
  double sweep_view_margin = -1.0;
  double sweep_min_height = 0.0;
  /// Camera 1 of the rig given to the Simulator is tilted by this much about its own x axis.
  /// The default rig's optical axes meet, which leaves the focal lengths undetermined by a
  /// single-marker wave; a tilt makes them skew (docs/calibration.md). Negative looks down.
  double camera1_tilt_deg = 0.0;

  /// kChess: moves in UCI notation ("e2e4"); repeated from the start when the script runs out.
  std::vector<std::string> chess_moves;

  double durationSeconds() const { return frames / fps; }
  Violations validate() const;
};

std::vector<std::string> scenarioNames();
/// Throws InputError("scenario", "name", name, "one of ...") for an unknown name.
ScenarioSpec scenarioByName(const std::string& name);

// ---- Chess board: square size 0.05 m, board centred at the world origin on the table. File a..h
// runs along world +x, rank 1..8 along world +y.
inline constexpr double kChessSquareSize = 0.05;

struct ChessSquare {
  int file = 0;  ///< 0 = a … 7 = h
  int rank = 0;  ///< 0 = rank 1 … 7 = rank 8
};

struct ChessMove {
  std::string uci;
  ChessSquare from;
  ChessSquare to;
};

/// Centre of a square on the table (z = 0).
Vec3 chessSquareCentre(const ChessSquare& square);
/// Parses "e2" into a square; throws InputError for anything else.
ChessSquare parseChessSquare(const std::string& text);
/// Parses the spec's move list; throws InputError naming the bad move.
std::vector<ChessMove> chessMoves(const ScenarioSpec& spec);

}  // namespace fingertrack::sim
