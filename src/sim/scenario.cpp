#include "fingertrack/sim/scenario.hpp"

#include <algorithm>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack::sim {

Violations OcclusionSettings::validate() const {
  Checks c;
  c.positive("occlusion.visible_min_s", visible_min_s)
      .atLeast("occlusion.visible_max_s", visible_max_s, visible_min_s)
      .positive("occlusion.occluded_min_s", occluded_min_s)
      .atLeast("occlusion.occluded_max_s", occluded_max_s, occluded_min_s);
  return c.take();
}

Violations ScenarioSpec::validate() const {
  Checks c;
  c.require(!name.empty(), "name", name, "must not be empty");
  c.inRange("fps", fps, 1.0, 10000.0);
  c.positive("exposure_s", exposure_s);
  c.require(exposure_s <= 1.0 / fps, "exposure_s", formatValue(exposure_s),
            "must not exceed the frame period 1/fps");
  c.atLeast("frames", frames, 1);
  c.finite("hand_centre.x", hand_centre.x())
      .finite("hand_centre.y", hand_centre.y())
      .finite("hand_centre.z", hand_centre.z());
  c.nonNegative("motion_half_extent.x", motion_half_extent.x())
      .nonNegative("motion_half_extent.y", motion_half_extent.y())
      .nonNegative("motion_half_extent.z", motion_half_extent.z());
  c.finite("yaw_deg", yaw_deg).inRange("pitch_deg", pitch_deg, -80.0, 80.0).finite("roll_deg", roll_deg);
  c.inRange("orientation_variation_deg", orientation_variation_deg, 0.0, 45.0);
  c.inRange("drift_speed", drift_speed, 0.0, 2.0);
  c.positive("sweep_peak_speed", sweep_peak_speed)
      .positive("sweep_peak_accel", sweep_peak_accel)
      .positive("sweep_length", sweep_length)
      .inRange("sweep_vertical_weight", sweep_vertical_weight, 0.0, 2.0);
  c.inRange("alpha_rest_deg", alpha_rest_deg, 0.0, 110.0)
      .inRange("alpha_variation_deg", alpha_variation_deg, 0.0, 45.0)
      .inRange("beta_ratio", beta_ratio, 0.0, 1.5)
      .inRange("alpha_bent_deg", alpha_bent_deg, 0.0, 110.0)
      .positive("bend_duration_s", bend_duration_s)
      .nonNegative("hold_duration_s", hold_duration_s)
      .positive("rest_duration_s", rest_duration_s)
      .inRange("grab_threshold_deg", grab_threshold_deg, 1.0, 110.0);
  c.require(alpha_rest_deg + alpha_variation_deg <= 110.0, "alpha_variation_deg",
            formatValue(alpha_variation_deg), "alpha_rest_deg + alpha_variation_deg must be <= 110");
  c.positive("tremor_min_hz", tremor_min_hz)
      .atLeast("tremor_max_hz", tremor_max_hz, tremor_min_hz)
      .inRange("tremor_rms", tremor_rms, 0.0, 0.005);
  c.inRange("static_reflections", static_reflections, 0, 200)
      .inRange("glints_per_image", glints_per_image, 0, 200);
  c.inRange("camera1_tilt_deg", camera1_tilt_deg, -45.0, 45.0)
      .inRange("sweep_view_margin", sweep_view_margin, -1.0, 0.45)
      .finite("sweep_min_height", sweep_min_height);
  for (const Violation& v : occlusion.validate()) c.require(false, v.key, v.value, v.rule);
  c.require(motion != MotionKind::kChess || !chess_moves.empty(), "chess_moves", "[]",
            "must list at least one move for the chess motion");
  return c.take();
}

namespace {

ScenarioSpec base(const std::string& name, std::uint64_t seed) {
  ScenarioSpec s;
  s.name = name;
  s.seed = seed;
  return s;
}

ScenarioSpec slowDrift(const std::string& name, std::uint64_t seed) {
  ScenarioSpec s = base(name, seed);
  s.motion = MotionKind::kDrift;
  s.drift_speed = 0.1;
  s.alpha_variation_deg = 4.0;
  s.orientation_variation_deg = 12.0;
  return s;
}

/// `slow` among `spurious_per_image` spurious blobs per image: two in five are static
/// reflections in the workspace (they triangulate like markers and the hand passes through
/// them), the rest transient glints anywhere in the image; at 50 some merge with markers.
ScenarioSpec clutter(const std::string& name, std::uint64_t seed, int spurious_per_image) {
  ScenarioSpec s = slowDrift(name, seed);
  s.frames = 6500;
  s.static_reflections = spurious_per_image * 2 / 5;
  s.glints_per_image = spurious_per_image - s.static_reflections;
  return s;
}

}  // namespace

std::vector<std::string> scenarioNames() {
  return {"static", "slow",  "fast",  "clutter20", "clutter50", "occlusion",
          "grab",   "nograb", "chess", "wave"};
}

ScenarioSpec scenarioByName(const std::string& name) {
  if (name == "static") {
    ScenarioSpec s = base(name, 101);
    s.motion = MotionKind::kStill;
    return s;
  }
  if (name == "slow") return slowDrift(name, 102);
  if (name == "fast") {
    ScenarioSpec s = base(name, 103);
    s.motion = MotionKind::kSweeps;
    s.alpha_variation_deg = 3.0;
    s.orientation_variation_deg = 8.0;
    return s;
  }
  if (name == "clutter20") return clutter(name, 104, 20);
  if (name == "clutter50") return clutter(name, 110, 50);
  if (name == "occlusion") {
    ScenarioSpec s = slowDrift(name, 105);
    s.frames = 9000;
    s.occlusion.enabled = true;
    return s;
  }
  if (name == "grab" || name == "nograb") {
    ScenarioSpec s = base(name, name == "grab" ? 106 : 107);
    s.motion = MotionKind::kFlexCycles;
    s.drift_speed = 0.05;
    s.orientation_variation_deg = 8.0;
    s.frames = 6500;
    if (name == "nograb") {
      // Fidgeting that a grab detector must ignore: at most 40°, 15° below the threshold.
      s.alpha_rest_deg = 20.0;
      s.alpha_bent_deg = 40.0;
      s.flex_grabs = false;
    }
    return s;
  }
  if (name == "chess") {
    ScenarioSpec s = base(name, 108);
    s.motion = MotionKind::kChess;
    s.frames = 7000;
    s.pitch_deg = 25.0;
    s.alpha_bent_deg = 80.0;
    s.chess_moves = {"e2e4", "g8f6", "d2d4", "e7e6", "c2c4", "d7d5",
                     "b1c3", "f8b4", "g1f3", "b8c6", "c1g5", "h7h6"};
    return s;
  }
  if (name == "wave") {
    // One ball waved through the whole workspace for 30 s, as a user calibrating the rig would:
    // isotropic sweeps at up to 2 m/s between targets drawn anywhere in the cameras' common view
    // (6 px inside every image border, 2 cm above the table), camera 1 tilted 15° down (it
    // still sees the table) so that one marker determines the focal lengths.
    ScenarioSpec s = base(name, 109);
    s.motion = MotionKind::kSweeps;
    s.frames = 3600;
    s.single_marker = true;
    s.camera1_tilt_deg = -15.0;
    s.hand_centre = Vec3(0.0, 0.0, 0.3);
    s.motion_half_extent = Vec3(0.8, 0.8, 0.6);
    s.sweep_anywhere = true;
    s.sweep_peak_speed = 2.0;
    s.sweep_peak_accel = 10.0;
    s.sweep_vertical_weight = 1.0;
    s.sweep_view_margin = 0.005;
    s.sweep_min_height = 0.02;
    return s;
  }
  throw InputError("scenario", "name", name, "must be one of " + joinWithCommas(scenarioNames()));
}

Vec3 chessSquareCentre(const ChessSquare& square) {
  return {(square.file - 3.5) * kChessSquareSize, (square.rank - 3.5) * kChessSquareSize, 0.0};
}

ChessSquare parseChessSquare(const std::string& text) {
  if (text.size() != 2 || text[0] < 'a' || text[0] > 'h' || text[1] < '1' || text[1] > '8')
    throw InputError("scenario", "chess square", text, "must be a file a-h and a rank 1-8");
  return {text[0] - 'a', text[1] - '1'};
}

std::vector<ChessMove> chessMoves(const ScenarioSpec& spec) {
  std::vector<ChessMove> moves;
  for (const std::string& uci : spec.chess_moves) {
    if (uci.size() != 4)
      throw InputError("scenario", "chess_moves", uci, "must be UCI like e2e4");
    ChessMove m{uci, parseChessSquare(uci.substr(0, 2)), parseChessSquare(uci.substr(2, 2))};
    if (m.from.file == m.to.file && m.from.rank == m.to.rank)
      throw InputError("scenario", "chess_moves", uci, "must move to a different square");
    moves.push_back(m);
  }
  return moves;
}

}  // namespace fingertrack::sim
