#include "fingertrack/evaluation/accuracy.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>

namespace fingertrack::evaluation {
namespace {

/// An identified marker farther than this from its own true marker is an identity swap.
constexpr double kSwapDistance = 0.005;
/// A blob within this distance of a visible marker's true projection is that marker's blob.
constexpr double kCentroidAssociationPx = 2.0;

GloveModel perturbedGlove(GloveModel glove, const Perturbation& p) {
  for (size_t i = 0; i < glove.link_lengths.size(); ++i) {
    glove.link_lengths[i] += (i % 2 == 0 ? 1.0 : -1.0) * p.link_length_error;
  }
  return glove;
}

Rig perturbedRig(const Rig& truth, const Perturbation& p) {
  std::vector<RigCamera> cameras = truth.cameras();
  for (size_t i = 0; i < cameras.size(); ++i) {
    CameraIntrinsics in = cameras[i].model.intrinsics();
    const double scale = 1.0 + (i % 2 == 0 ? 1.0 : -1.0) * p.focal_error_fraction;
    in.fx_px *= scale;
    in.fy_px *= scale;
    cameras[i].model = CameraModel(in);
  }
  if (cameras.size() > 1 && p.rotation_error_deg != 0.0) {
    const Vec3 axis = Vec3(1.0, 2.0, 3.0).normalized();
    cameras[1].T_world_cam.linear() =
        cameras[1].T_world_cam.linear() *
        Eigen::AngleAxisd(degToRad(p.rotation_error_deg), axis).toRotationMatrix();
  }
  return Rig(cameras);
}

double nearestBlobDistanceSquared(const std::vector<Blob>& blobs, const Vec2& pixel) {
  double best = std::numeric_limits<double>::infinity();
  for (const Blob& blob : blobs) best = std::min(best, (blob.centroid_px - pixel).squaredNorm());
  return best;
}

}  // namespace

Percentiles percentiles(std::vector<double> samples) {
  if (samples.empty()) return {};
  auto at = [&](double q) {
    const size_t k = std::min(samples.size() - 1,
                              static_cast<size_t>(std::floor(q * static_cast<double>(samples.size()))));
    std::nth_element(samples.begin(), samples.begin() + static_cast<std::ptrdiff_t>(k), samples.end());
    return samples[k];
  };
  return {at(0.50), at(0.99)};
}

std::vector<AccuracyRun> defaultAccuracyRuns() {
  std::vector<AccuracyRun> runs;
  for (const char* name : {"static", "slow", "fast", "clutter20", "occlusion"}) {
    runs.push_back({name, sim::scenarioByName(name), {}, 0});
  }
  runs.push_back({"slow_glove_error", sim::scenarioByName("slow"), {0.0005, 0.0, 0.0}, 0});
  runs.push_back({"slow_calibration_error", sim::scenarioByName("slow"), {0.0, 0.002, 0.05}, 0});
  return runs;
}

AccuracyResult runAccuracy(const AccuracyRun& run, const sim::SimRigOptions& rig_options,
                           const ReconstructionOptions& options) {
  sim::ScenarioSpec spec = run.scenario;
  if (run.frames > 0) spec.frames = run.frames;
  const GloveModel true_glove;
  sim::Simulator simulator(sim::makeRig(rig_options), true_glove, spec);
  Reconstructor reconstructor(perturbedRig(simulator.rig(), run.perturbation),
                              perturbedGlove(true_glove, run.perturbation), options);

  AccuracyResult result;
  result.name = run.name.empty() ? spec.name : run.name;
  result.frames = spec.frames;
  result.fps = spec.fps;
  result.exposure_s = spec.exposure_s;

  std::vector<Image> images;
  std::vector<ImageView> views;
  sim::FrameTruth truth;
  Reconstruction reconstruction;
  std::vector<double> segment_us, candidates_us, match_us, total_us;
  double centroid_sq = 0.0, marker_sq = 0.0, render_ms = 0.0;
  const int cameras = simulator.rig().cameraCount();

  for (int index = 0; index < spec.frames; ++index) {
    const auto render_start = std::chrono::steady_clock::now();
    simulator.render(index, images, truth);
    render_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() -
                                                           render_start).count();
    views.clear();
    for (const Image& image : images) views.push_back(image.view());
    reconstructor.process(views, std::nullopt, reconstruction);

    const StageTimes& t = reconstruction.times;
    segment_us.push_back(t.segment_us);
    candidates_us.push_back(t.candidates_us);
    match_us.push_back(t.match_us);
    total_us.push_back(t.segment_us + t.candidates_us + t.match_us);

    for (int c = 0; c < cameras; ++c) {
      for (int m = 0; m < kMarkerCount; ++m) {
        if (!truth.visible[static_cast<size_t>(c)][static_cast<size_t>(m)]) continue;
        const double d2 = nearestBlobDistanceSquared(
            reconstruction.blobs[static_cast<size_t>(c)],
            truth.projected_px[static_cast<size_t>(c)][static_cast<size_t>(m)]);
        if (d2 > kCentroidAssociationPx * kCentroidAssociationPx) continue;
        centroid_sq += d2;
        ++result.centroid_samples;
      }
    }

    const ChainMatch& chain = reconstruction.chain;
    bool swapped = false;
    for (int m = 0; m < kMarkerCount; ++m) {
      if (!chain.found(m)) continue;
      const double error = (chain.positions[static_cast<size_t>(m)] - truth.markers[static_cast<size_t>(m)]).norm();
      if (error > kSwapDistance) {
        swapped = true;
        continue;
      }
      marker_sq += error * error;
      ++result.marker_samples;
    }
    if (swapped) ++result.identity_swaps;
    if (truth.allVisible()) {
      ++result.eligible_frames;
      if (chain.full() && !swapped) ++result.full_chain_frames;
    }
  }

  auto rms = [](double sum_sq, long n) { return n > 0 ? std::sqrt(sum_sq / static_cast<double>(n)) : 0.0; };
  result.centroid_rmse_px = rms(centroid_sq, result.centroid_samples);
  result.marker_rmse_mm = 1000.0 * rms(marker_sq, result.marker_samples);
  result.full_chain_fraction = result.eligible_frames > 0
                                   ? static_cast<double>(result.full_chain_frames) / result.eligible_frames
                                   : 0.0;
  result.segment_us = percentiles(segment_us);
  result.candidates_us = percentiles(candidates_us);
  result.match_us = percentiles(match_us);
  result.reconstruct_us = percentiles(total_us);
  result.render_ms_mean = spec.frames > 0 ? render_ms / spec.frames : 0.0;
  return result;
}

namespace {

std::string number(double value) {
  if (!std::isfinite(value)) return "null";
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.6g", value);
  return buffer;
}

}  // namespace

std::string accuracyJson(const std::vector<AccuracyResult>& results, const std::string& machine) {
  std::string json = "{\n  \"machine\": \"" + machine + "\",\n  \"scenarios\": {";
  for (size_t i = 0; i < results.size(); ++i) {
    const AccuracyResult& r = results[i];
    const std::vector<std::pair<std::string, std::string>> fields = {
        {"frames", std::to_string(r.frames)},
        {"fps", number(r.fps)},
        {"exposure_s", number(r.exposure_s)},
        {"centroid_rmse_px", number(r.centroid_rmse_px)},
        {"marker_rmse_mm", number(r.marker_rmse_mm)},
        {"eligible_frames", std::to_string(r.eligible_frames)},
        {"full_chain_fraction", number(r.full_chain_fraction)},
        {"identity_swaps", std::to_string(r.identity_swaps)},
        {"segment_p50_us", number(r.segment_us.p50)},
        {"segment_p99_us", number(r.segment_us.p99)},
        {"candidates_p50_us", number(r.candidates_us.p50)},
        {"candidates_p99_us", number(r.candidates_us.p99)},
        {"match_p50_us", number(r.match_us.p50)},
        {"match_p99_us", number(r.match_us.p99)},
        {"reconstruct_p50_us", number(r.reconstruct_us.p50)},
        {"reconstruct_p99_us", number(r.reconstruct_us.p99)},
        {"render_ms_mean", number(r.render_ms_mean)},
    };
    json += (i ? ",\n" : "\n") + std::string("    \"") + r.name + "\": {";
    for (size_t f = 0; f < fields.size(); ++f) {
      json += (f ? ", " : "") + std::string("\"") + fields[f].first + "\": " + fields[f].second;
    }
    json += "}";
  }
  return json + "\n  }\n}\n";
}

std::string accuracyTable(const std::vector<AccuracyResult>& results) {
  std::string table =
      "| scenario | frames | eligible | centroid RMSE px | marker RMSE mm | full chain | swaps | "
      "segment p50/p99 µs | candidates p50/p99 µs | match p50/p99 µs |\n"
      "|---|---|---|---|---|---|---|---|---|---|\n";
  char line[512];
  for (const AccuracyResult& r : results) {
    std::snprintf(line, sizeof line,
                  "| %s | %d | %d | %.4f | %.4f | %.5f | %d | %.0f / %.0f | %.1f / %.1f | %.1f / %.1f |\n",
                  r.name.c_str(), r.frames, r.eligible_frames, r.centroid_rmse_px, r.marker_rmse_mm,
                  r.full_chain_fraction, r.identity_swaps, r.segment_us.p50, r.segment_us.p99,
                  r.candidates_us.p50, r.candidates_us.p99, r.match_us.p50, r.match_us.p99);
    table += line;
  }
  return table;
}

}  // namespace fingertrack::evaluation
