#include "calibration_bench.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack::bench {
namespace {

using calibration::CalibrationMetrics;
using calibration::CalibrationScenario;

std::vector<CalibrationBenchRun> scenarios(const CalibrationBenchOptions& o) {
  CalibrationScenario base;
  base.wave.samples = o.samples;
  base.wave.noise_px = o.noise_px;
  base.wave.outlier_fraction = o.outlier_fraction;
  base.wave.seed = o.seed;
  for (auto* capture : {&base.glove_capture, &base.wand_capture}) {
    capture->noise_px = o.noise_px;
    capture->outlier_fraction = o.outlier_fraction;
  }
  base.glove_capture.frames = o.glove_frames;
  base.glove_capture.seed = o.seed + 1;
  base.wand_capture.frames = o.wand_frames;
  base.wand_capture.seed = o.seed + 2;
  base.held_out.seed = o.seed + 1000;

  std::vector<CalibrationBenchRun> runs;
  CalibrationScenario converging = base;
  converging.name = "converging";
  converging.wand = true;
  runs.push_back({converging, "default rig (axes meet at 75°): wave + glove + wand", {}});
  CalibrationScenario glove_only = base;
  glove_only.name = "converging_glove";
  runs.push_back({glove_only, "default rig: wave + glove only (no prop)", {}});
  CalibrationScenario parallel = converging;
  parallel.name = "near_parallel";
  parallel.rig.near_parallel = true;
  runs.push_back({parallel, "near-parallel rig (0.3 m, 1° toe-in): wave + glove + wand", {}});
  return runs;
}

std::string number(double value, int decimals) {
  if (!std::isfinite(value)) return "null";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", decimals, value);
  return buffer;
}

}  // namespace

std::vector<CalibrationBenchRun> runCalibrationBench(const CalibrationBenchOptions& o) {
  Checks checks;
  checks.atLeast("samples", o.samples, 100).atLeast("glove_frames", o.glove_frames, 1).atLeast("wand_frames", o.wand_frames, 1);
  checks.nonNegative("noise_px", o.noise_px).inRange("outlier_fraction", o.outlier_fraction, 0.0, 0.5);
  throwIfInvalid("fingertrack-bench calibration", checks.take(), "--");
  std::vector<CalibrationBenchRun> all = scenarios(o);
  std::vector<CalibrationBenchRun> runs;
  for (const std::string& name : o.scenarios)
    if (std::none_of(all.begin(), all.end(), [&](const CalibrationBenchRun& r) { return r.scenario.name == name; }))
      throw InputError("fingertrack-bench calibration", "--scenario", name, "must be converging, converging_glove or near_parallel");
  for (CalibrationBenchRun& run : all) {
    if (!o.scenarios.empty() && std::find(o.scenarios.begin(), o.scenarios.end(), run.scenario.name) == o.scenarios.end())
      continue;
    run.metrics = calibration::runCalibrationScenario(run.scenario);
    runs.push_back(std::move(run));
  }
  return runs;
}

bool calibrationGoalsMet(const CalibrationMetrics& m, const CalibrationGoals& g) {
  return m.reprojection_ratio <= g.reprojection_ratio && m.focal_error_pct <= g.focal_error_pct &&
         m.rotation_error_deg <= g.rotation_error_deg && m.translation_direction_error_deg <= g.translation_direction_error_deg &&
         m.baseline_error_pct_tape <= g.baseline_error_pct && m.baseline_error_pct_distances <= g.baseline_error_pct &&
         m.triangulation_ratio <= g.triangulation_ratio && m.cpu_seconds <= g.seconds;
}

namespace {

struct Column {
  const char* heading;
  std::string (*value)(const CalibrationBenchRun&);
};

const std::vector<Column>& columns() {
  static const std::vector<Column> list = {
      {"samples", [](const CalibrationBenchRun& r) { return std::to_string(r.metrics.samples); }},
      {"reproj. RMS px", [](const CalibrationBenchRun& r) { return number(r.metrics.reprojection_rmse_px, 3); }},
      {"reproj. ratio", [](const CalibrationBenchRun& r) { return number(r.metrics.reprojection_ratio, 3); }},
      {"focal σ %", [](const CalibrationBenchRun& r) { return number(r.metrics.focal_sigma_pct, 3); }},
      {"focal err %", [](const CalibrationBenchRun& r) { return number(r.metrics.focal_error_pct, 3); }},
      {"rotation err °", [](const CalibrationBenchRun& r) { return number(r.metrics.rotation_error_deg, 4); }},
      {"direction err °", [](const CalibrationBenchRun& r) { return number(r.metrics.translation_direction_error_deg, 4); }},
      {"baseline err % (tape)", [](const CalibrationBenchRun& r) { return number(r.metrics.baseline_error_pct_tape, 3); }},
      {"baseline err % (glove/wand)", [](const CalibrationBenchRun& r) { return number(r.metrics.baseline_error_pct_distances, 3); }},
      {"triangulation ratio", [](const CalibrationBenchRun& r) { return number(r.metrics.triangulation_ratio, 2); }},
      {"s (wall)", [](const CalibrationBenchRun& r) { return number(r.metrics.seconds, 2); }},
      {"s (CPU)", [](const CalibrationBenchRun& r) { return number(r.metrics.cpu_seconds, 2); }},
      {"goals", [](const CalibrationBenchRun& r) { return std::string(calibrationGoalsMet(r.metrics) ? "met" : "MISSED"); }},
  };
  return list;
}

}  // namespace

std::string calibrationTable(const std::vector<CalibrationBenchRun>& runs) {
  std::string text;
  for (const CalibrationBenchRun& run : runs) {
    text += run.scenario.name + " — " + run.description + "\n";
    for (const Column& column : columns()) {
      char line[160];
      std::snprintf(line, sizeof line, "  %-28s %s\n", column.heading, column.value(run).c_str());
      text += line;
    }
  }
  return text;
}

std::string calibrationJson(const std::vector<CalibrationBenchRun>& runs, const std::string& machine) {
  std::string text = "{\n  \"machine\": \"" + machine + "\",\n  \"scenarios\": {";
  for (size_t i = 0; i < runs.size(); ++i) {
    const CalibrationMetrics& m = runs[i].metrics;
    const std::vector<std::pair<std::string, std::string>> fields = {
        {"description", "\"" + runs[i].description + "\""},
        {"samples", std::to_string(m.samples)},
        {"outliers", std::to_string(m.outliers)},
        {"true_outliers", std::to_string(m.true_outliers)},
        {"ball_frames_used", std::to_string(m.ball_frames_used)},
        {"reprojection_rmse_px", number(m.reprojection_rmse_px, 5)},
        {"true_reprojection_rmse_px", number(m.true_reprojection_rmse_px, 5)},
        {"reprojection_ratio", number(m.reprojection_ratio, 5)},
        {"focal_sigma_pct", number(m.focal_sigma_pct, 5)},
        {"focal_error_pct", number(m.focal_error_pct, 5)},
        {"principal_error_px", number(m.principal_error_px, 4)},
        {"rotation_error_deg", number(m.rotation_error_deg, 5)},
        {"rotation_sigma_deg", number(m.result.rotation_sigma_deg, 5)},
        {"translation_direction_error_deg", number(m.translation_direction_error_deg, 5)},
        {"translation_direction_sigma_deg", number(m.result.translation_direction_sigma_deg, 5)},
        {"baseline_error_pct", number(std::max(m.baseline_error_pct_tape, m.baseline_error_pct_distances), 5)},
        {"baseline_error_pct_tape", number(m.baseline_error_pct_tape, 5)},
        {"baseline_error_pct_glove_wand", number(m.baseline_error_pct_distances, 5)},
        {"triangulation_rmse_mm", number(1e3 * m.triangulation_rmse_m, 4)},
        {"true_triangulation_rmse_mm", number(1e3 * m.true_triangulation_rmse_m, 4)},
        {"triangulation_ratio", number(m.triangulation_ratio, 4)},
        {"triangulation_ratio_tape", number(m.triangulation_ratio_tape, 4)},
        {"triangulation_ratio_unaligned", number(m.triangulation_ratio_unaligned, 4)},
        {"seconds", number(m.seconds, 3)},
        {"cpu_seconds", number(m.cpu_seconds, 3)},
        {"goals_met", calibrationGoalsMet(m) ? "true" : "false"},
    };
    text += std::string(i ? "," : "") + "\n    \"" + runs[i].scenario.name + "\": {";
    for (size_t f = 0; f < fields.size(); ++f) text += std::string(f ? "," : "") + "\n      \"" + fields[f].first + "\": " + fields[f].second;
    text += "\n    }";
  }
  return text + "\n  }\n}\n";
}

std::string calibrationMarkdown(const std::vector<CalibrationBenchRun>& runs) {
  std::string text =
      "`fingertrack-bench calibration`: per rig a simulated 30 s wave (" +
      (runs.empty() ? std::string("0") : std::to_string(runs.front().scenario.wave.samples)) +
      " samples, 0.1 px centroid noise, 10 % gross outliers) with a glove capture and a wand capture "
      "(the same noise and outliers, blobs unordered), solved from a focal guess of the image width; "
      "docs/calibration.md defines every figure. The triangulation ratio is measured on a held-out "
      "trajectory after the best rigid alignment, with the glove/wand scale. Goals (issue 5): "
      "reprojection ratio ≤ 1.05, focal error ≤ 0.5 %, rotation ≤ 0.05°, direction ≤ 0.1°, baseline ≤ 0.2 % "
      "both ways, triangulation ratio ≤ 1.2, ≤ 5 s of CPU for 3,000 samples (the solver runs on one thread; "
      "the wall time includes waiting for a core on a machine shared with other jobs).\n\n| |";
  for (const CalibrationBenchRun& run : runs) text += " " + run.scenario.name + " |";
  text += "\n|---|";
  for (size_t i = 0; i < runs.size(); ++i) text += "---|";
  text += "\n";
  for (const Column& column : columns()) {
    text += std::string("| ") + column.heading + " |";
    for (const CalibrationBenchRun& run : runs) text += " " + column.value(run) + " |";
    text += "\n";
  }
  return text;
}

}  // namespace fingertrack::bench
