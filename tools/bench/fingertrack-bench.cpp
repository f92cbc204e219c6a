// fingertrack-bench: the one place numbers come from. Runs the simulator in-process over named
// scenarios and reports accuracy and stage timings (`accuracy`), and the daemon's latency in real
// time (`latency`), as a table (people), JSON (machines) or docs/benchmarks.md sections.
#include <fstream>
#include <iostream>
#include <system_error>
#include <thread>

#include <sys/utsname.h>

#include <CLI/CLI.hpp>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/core/validation.hpp"
#include "benchmarks_doc.hpp"
#include "fingertrack/daemon/private_netns.hpp"
#include "fingertrack/evaluation/accuracy.hpp"
#include "latency.hpp"
#include "calibration_bench.hpp"
#include "perf.hpp"
#include "rig_bench.hpp"

namespace {

using namespace fingertrack;

/// Frames of each seeded NEES run of `slow` (2.5 s at 120 fps).
constexpr int kNeesFramesPerRun = 300;

std::string machineDescription() {
  std::ifstream cpuinfo("/proc/cpuinfo");
  std::string line, model = "unknown CPU";
  while (std::getline(cpuinfo, line)) {
    if (line.rfind("model name", 0) == 0) {
      model = line.substr(line.find(':') + 2);
      break;
    }
  }
  utsname name{};
  uname(&name);
  return model + ", " + std::to_string(std::thread::hardware_concurrency()) + " cores, " +
         name.sysname + " " + name.release;
}

void writeFile(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out) throw InputError(path, "", "", "cannot be written");
}

struct AccuracyReport {
  std::vector<evaluation::AccuracyResult> results;
  std::string table;
  std::string tracking;
};

AccuracyReport runAccuracyRuns(const std::vector<std::string>& names, int frames, int nees_runs) {
  std::vector<evaluation::AccuracyRun> runs;
  for (evaluation::AccuracyRun& run : evaluation::defaultAccuracyRuns()) {
    if (names.empty() || std::find(names.begin(), names.end(), run.name) != names.end()) {
      run.frames = frames;
      runs.push_back(std::move(run));
    }
  }
  for (const std::string& name : names) {
    const bool known = std::any_of(runs.begin(), runs.end(), [&](const auto& r) { return r.name == name; });
    if (!known) {
      std::vector<std::string> all;
      for (const auto& run : evaluation::defaultAccuracyRuns()) all.push_back(run.name);
      throw InputError("command line", "--scenario", name, "must be one of " + joinWithCommas(all));
    }
  }
  AccuracyReport report;
  for (const evaluation::AccuracyRun& run : runs) {
    std::cerr << "running " << run.name << " ..." << std::flush;
    report.results.push_back(evaluation::runAccuracy(run));
    std::cerr << " " << report.results.back().frames << " frames\n";
  }
  if (nees_runs > 0) {
    std::cerr << "running NEES over " << nees_runs << " seeded runs of slow ..." << std::flush;
    report.results.push_back(evaluation::runNees("slow", nees_runs, kNeesFramesPerRun));
    std::cerr << " done\n";
  }
  report.table = evaluation::accuracyTable(report.results);
  report.tracking = evaluation::trackingTable(report.results);
  std::cout << report.table << "\n" << report.tracking;
  return report;
}

std::vector<bench::DocSection> accuracySections(const AccuracyReport& report) {
  return {{"Reconstruction accuracy (simulated rig, ground truth)",
           "Raw reconstruction only: segmentation, epipolar candidates, triangulation and the chain\n"
           "matcher, no filter. `eligible` counts frames with all four markers visible in both views;\n"
           "`full chain` is the fraction of those with the chain identified; `swaps` counts frames\n"
           "with an identified marker more than 5 mm from its own true marker; `with prior` is the\n"
           "same for the tracker's own reconstruction, which the filter's prediction guided. Frames\n"
           "where a marker merges with a reflection are not eligible; the JSON counts them\n"
           "(`merged_frames`) and gives their full-chain fractions (`merged_full_chain_fraction`,\n"
           "`prior_merged_full_chain_fraction`). `slow_glove_error`\n"
           "gives the tracker link lengths 0.5 mm off; `slow_calibration_error` a calibration with\n"
           "0.2 % focal and 0.05° rotation error. Timings are per stereo pair on one core.\n\n" +
               report.table},
          {"Tracking (issue 3)",
           "The tracker on the same frames: the filter's prediction is the matcher's prior, markers\n"
           "the chain misses are looked for as single-camera blobs near their predicted pixels, the\n"
           "EKF is updated and the grab gesture read from its flexion. `tip` is the fingertip hot spot\n"
           "of every published pose (tracking or predicting); `raw tip` the same point from the raw\n"
           "full chain without prior or filter. `tracked` = frames published as tracking with the tip\n"
           "within 5 mm, over all frames. Roll only counts frames with α + β ≥ 20°. Grab truth is the\n"
           "script's gesture timeline: a GRAB is dated at the middle of the scripted bend, a RELEASE at\n"
           "the middle of the stretch; latency = detection − that instant (negative: early).\n\n" +
               report.tracking}};
}

bench::LatencyResult runLatencyRun(const bench::LatencyOptions& options) {
  const bench::LatencyResult result = bench::runLatency(options);
  std::cout << bench::latencyTable(result);
  return result;
}

bench::DocSection latencySection(const bench::LatencyResult& result) {
  return {"Latency (issue 4)", bench::latencyMarkdown(result)};
}

struct Outputs {
  std::string json;
  std::string markdown;
};

/// What one benchmark contributes: its JSON object and its sections of docs/benchmarks.md.
struct BenchReport {
  std::string key;
  std::string json;
  std::vector<bench::DocSection> sections;
};

BenchReport accuracyReport(const std::vector<std::string>& names, int frames, int nees_runs,
                           const std::string& machine) {
  const AccuracyReport report = runAccuracyRuns(names, frames, nees_runs);
  return {"accuracy", evaluation::accuracyJson(report.results, machine), accuracySections(report)};
}

BenchReport latencyReport(const bench::LatencyOptions& options, const std::string& machine) {
  const bench::LatencyResult result = runLatencyRun(options);
  return {"latency", bench::latencyJson(result, machine), {latencySection(result)}};
}

BenchReport perfReport(const bench::PerfOptions& options, const std::string& machine) {
  const bench::PerfResult result = bench::runPerf(options);
  std::cout << bench::perfTable(result);
  return {"perf", bench::perfJson(result, machine), {{"Performance (issue 7)", bench::perfMarkdown(result)}}};
}

BenchReport calibrationReport(const bench::CalibrationBenchOptions& options, const std::string& machine) {
  const std::vector<bench::CalibrationBenchRun> runs = bench::runCalibrationBench(options);
  std::cout << bench::calibrationTable(runs);
  return {"calibration", bench::calibrationJson(runs, machine),
          {{"Calibration (issue 5)", bench::calibrationMarkdown(runs)}}};
}

BenchReport rigReport(const bench::RigBenchOptions& options, const std::string& machine) {
  const bench::RigBenchResult result = bench::runRigBench(options);
  const std::string table = bench::rigBenchTable(result);
  std::cout << table;
  return {"rig", bench::rigBenchJson(result, machine),
          {{"Virtual GigE Vision rig (issue 6)",
            "`fingertrack-sim serve`'s cameras served in process to the daemon on `aravis:…` in a\n"
            "private network namespace (docs/virtual_rig.md defines every figure).\n\n```\n" + table + "```\n"}}};
}

/// One report is written as it is; several as one JSON object keyed by benchmark.
void writeReports(const std::vector<BenchReport>& reports, const std::string& machine, const Outputs& out) {
  if (!out.json.empty()) {
    std::string json = reports.size() == 1 ? reports.front().json : "{\n";
    if (reports.size() > 1) {
      for (std::size_t i = 0; i < reports.size(); ++i)
        json += (i == 0 ? "\"" : ",\n\"") + reports[i].key + "\": " + reports[i].json;
      json += "}\n";
    }
    writeFile(out.json, json);
  }
  if (!out.markdown.empty()) {
    std::vector<bench::DocSection> sections;
    for (const BenchReport& report : reports)
      sections.insert(sections.end(), report.sections.begin(), report.sections.end());
    bench::writeBenchmarksDoc(out.markdown, machine, sections);
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"fingertrack-bench: accuracy, timing and latency of fingertrack on the simulated rig"};
  app.require_subcommand(0, 1);
  std::vector<std::string> names;
  int frames = 0;
  int nees_runs = 50;
  Outputs out;
  bench::LatencyOptions latency_options;
  bool host_network = false;
  CLI::App* accuracy = app.add_subcommand("accuracy", "reconstruction accuracy per scenario (default)");
  CLI::App* latency = app.add_subcommand(
      "latency", "the daemon in real time on pre-rendered frames: pair complete -> lcm_publish returned");
  CLI::App* all = app.add_subcommand(
      "all", "accuracy, latency, calibration, perf and rig in turn: what docs/benchmarks.md holds");
  CLI::App* calibration = app.add_subcommand(
      "calibration", "stereo self-calibration on simulated waves with glove and wand captures (issue 5)");
  bench::CalibrationBenchOptions calibration_options;
  calibration->add_option("--json", out.json, "write the results as JSON to this file");
  calibration->add_option("--markdown", out.markdown, "write the Calibration section of docs/benchmarks.md-style Markdown");
  calibration->add_option("--scenario", calibration_options.scenarios,
                          "converging, converging_glove or near_parallel (repeatable; default: all)");
  calibration->add_option("--samples", calibration_options.samples, "wave samples")->capture_default_str();
  calibration->add_option("--glove-frames", calibration_options.glove_frames, "glove capture frames")->capture_default_str();
  calibration->add_option("--wand-frames", calibration_options.wand_frames, "wand capture frames")->capture_default_str();
  calibration->add_option("--noise-px", calibration_options.noise_px, "centroid noise, pixels")->capture_default_str();
  calibration->add_option("--outlier-fraction", calibration_options.outlier_fraction, "share of gross outliers")
      ->capture_default_str();
  calibration->add_option("--seed", calibration_options.seed, "simulation seed")->capture_default_str();
  CLI::App* perf = app.add_subcommand(
      "perf", "segmentation vs OpenCV vs a memory read, and the full pair, on cold frames");
  bench::PerfOptions perf_options;
  perf->add_option("--json", out.json, "write the results as JSON to this file");
  perf->add_option("--markdown", out.markdown, "write the Performance section of docs/benchmarks.md-style Markdown");
  perf->add_option("--ring-mib", perf_options.ring_mib, "frame ring size, MiB (0: 4 x the last-level cache)");
  perf->add_option("--repeats", perf_options.repeats, "passes per method")->capture_default_str();
  perf->add_option("--distinct-pairs", perf_options.distinct_pairs, "rendered pairs per configuration")
      ->capture_default_str();
  perf->add_option("--opencv-stride", perf_options.opencv_stride, "OpenCV baselines on every n-th frame")
      ->capture_default_str();
  perf->add_flag("!--no-tables", perf_options.tables, "skip the resolution and clutter tables");
  CLI::App* rig = app.add_subcommand(
      "rig", "the virtual GigE Vision rig served in process to the daemon on aravis:… (issue 6)");
  bench::RigBenchOptions rig_options;
  rig->add_option("--json", out.json, "write the results as JSON to this file");
  rig->add_option("--markdown", out.markdown,
                  "write the Virtual GigE Vision rig section of docs/benchmarks.md-style Markdown");
  rig->add_option("--scenario", rig_options.rig.scenario, "scenario served")->capture_default_str();
  rig->add_option("--width", rig_options.rig.width_px, "image width, px")->capture_default_str();
  rig->add_option("--height", rig_options.rig.height_px, "image height, px")->capture_default_str();
  rig->add_option("--fps", rig_options.rig.fps_hz, "frame rate, Hz")->capture_default_str();
  rig->add_option("--seconds", rig_options.seconds, "length of the daemon run, s")->capture_default_str();
  rig->add_option("--packet-loss", rig_options.rig.packet_loss, "share of GVSP packets dropped")->capture_default_str();
  rig->add_option("--packet-size", rig_options.rig.packet_size_bytes, "GevSCPSPacketSize, bytes")->capture_default_str();
  for (CLI::App* command : {rig, all})
    command->add_flag(command == all ? "--rig-realtime" : "--realtime", rig_options.rig.realtime_serving,
                      "the virtual cameras' serving threads run SCHED_FIFO");
  for (CLI::App* command : {static_cast<CLI::App*>(&app), accuracy, latency, all}) {
    command->add_option("--json", out.json, "write the results as JSON to this file");
    command->add_option("--markdown", out.markdown,
                        "write this command's sections of docs/benchmarks.md-style Markdown into this "
                        "file (other sections are kept)");
  }
  for (CLI::App* command : {static_cast<CLI::App*>(&app), accuracy, all}) {
    command->add_option("--scenario", names, "scenario to run (repeatable; default: all)");
    command->add_option("--frames", frames, "frames per scenario (default: each scenario's own)")
        ->check(CLI::Range(0, 10'000'000));
    command->add_option("--nees-runs", nees_runs, "seeded runs of slow for the NEES (0: skip)")
        ->check(CLI::Range(0, 10'000));
  }
  for (CLI::App* command : {latency, all}) {
    command->add_option(command == all ? "--latency-scenario" : "--scenario", latency_options.scenario,
                        "the sim scenario the daemon tracks")
        ->capture_default_str();
    command->add_option("--seconds", latency_options.seconds, "length of the daemon run, seconds")
        ->capture_default_str();
    command->add_option("--baseline-seconds", latency_options.baseline_seconds,
                        "length of the tracker-free baseline run (0: none), seconds")
        ->capture_default_str();
    command->add_option("--fps", latency_options.fps_hz, "frame rate, Hz")->capture_default_str();
    command->add_option("--prerender-frames", latency_options.prerender_frames,
                        "frame sets rendered before the run and played in a ring (2.6 MB each)")
        ->capture_default_str();
    command->add_option("--lcm-url", latency_options.lcm_url, "where the daemon publishes")->capture_default_str();
    command->add_flag("--host-network", host_network,
                      "publish in the host's network namespace instead of a private one (needs a "
                      "multicast route)");
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    std::cerr << "fingertrack-bench: " << e.what() << '\n';
    return kExitBadInput;
  }
  const bool publishes = latency->parsed() || all->parsed() || rig->parsed();
  latency_options.private_netns = !host_network;
  try {
    // Before any thread starts: every thread started later inherits the namespace.
    if (publishes && !host_network) enterPrivateNetworkNamespace();
  } catch (const std::system_error& e) {
    std::cerr << "fingertrack-bench: cannot set up a private network namespace: " << e.what()
              << " (--host-network publishes in the host's)\n";
    return 1;
  }
  try {
    const std::string machine = machineDescription();
    std::vector<BenchReport> reports;
    if (rig->parsed()) {
      reports.push_back(rigReport(rig_options, machine));
    } else if (perf->parsed()) {
      reports.push_back(perfReport(perf_options, machine));
    } else if (calibration->parsed()) {
      reports.push_back(calibrationReport(calibration_options, machine));
    } else if (latency->parsed()) {
      reports.push_back(latencyReport(latency_options, machine));
    } else if (all->parsed()) {
      reports.push_back(accuracyReport(names, frames, nees_runs, machine));
      reports.push_back(latencyReport(latency_options, machine));
      reports.push_back(calibrationReport(calibration_options, machine));
      reports.push_back(perfReport(perf_options, machine));
      reports.push_back(rigReport(rig_options, machine));
    } else {
      reports.push_back(accuracyReport(names, frames, nees_runs, machine));
    }
    writeReports(reports, machine, out);
    return 0;
  } catch (const InputError& e) {
    std::cerr << "fingertrack-bench: " << e.what() << "\n";
    return kExitBadInput;
  }
}
