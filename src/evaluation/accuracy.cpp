#include "fingertrack/evaluation/accuracy.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <utility>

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
  for (const char* name : {"static", "slow", "fast", "clutter20", "clutter50", "occlusion"}) {
    runs.push_back({name, sim::scenarioByName(name), {}, 0});
  }
  for (const char* name : {"grab", "nograb", "chess"}) {
    runs.push_back({name, sim::scenarioByName(name), {}, 0});
  }
  runs.push_back({"slow_glove_error", sim::scenarioByName("slow"), {0.0005, 0.0, 0.0}, 0});
  runs.push_back({"slow_calibration_error", sim::scenarioByName("slow"), {0.0, 0.002, 0.05}, 0});
  return runs;
}

namespace {

/// Per-run sums of squared errors and counts, turned into RMS values at the end.
struct Rms {
  double sum_sq = 0.0;
  long n = 0;
  void add(double error) {
    sum_sq += error * error;
    ++n;
  }
  double value() const { return n > 0 ? std::sqrt(sum_sq / static_cast<double>(n)) : 0.0; }
};

double angleBetween(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

/// Rotation vector of R_a^T R_b: the right-perturbation error taking a to b.
Vec3 rotationError(const Mat3& a, const Mat3& b) {
  const Eigen::AngleAxisd error(a.transpose() * b);
  return error.angle() * error.axis();
}

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

/// Scores detected events against the scripted instants: a detection inside a gesture's window
/// matches it (one to one); latency is the detection minus the scripted instant.
struct EventScore {
  int detected = 0, truths = 0, matched = 0;
  double latency_sum_s = 0.0;
};

template <typename Window, typename Instant>
EventScore scoreEvents(const std::vector<double>& detections_s,
                       const std::vector<sim::GrabInterval>& gestures, double duration_s,
                       Window window, Instant instant) {
  EventScore score;
  // Gestures the run cuts off are not scored, and neither are detections from their time on.
  double scored_until_s = duration_s;
  for (const sim::GrabInterval& g : gestures) {
    if (window(g).second > duration_s) scored_until_s = std::min(scored_until_s, g.start_s);
  }
  for (const double t : detections_s) score.detected += t < scored_until_s ? 1 : 0;
  std::vector<bool> used(detections_s.size(), false);
  for (const sim::GrabInterval& g : gestures) {
    const auto [from, to] = window(g);
    if (to > duration_s) continue;
    ++score.truths;
    for (size_t k = 0; k < detections_s.size(); ++k) {
      if (used[k] || detections_s[k] < from || detections_s[k] >= to) continue;
      used[k] = true;
      ++score.matched;
      score.latency_sum_s += detections_s[k] - instant(g);
      break;
    }
  }
  return score;
}

/// Identified markers against the true ones: errors, swaps and full chains.
struct ChainScore {
  Rms marker;
  int swaps = 0, eligible = 0, full_chains = 0;
  /// Frames with every marker drawn but at least one merged with another blob, and of those the
  /// ones with the chain identified (its markers within kSwapDistance, merged or not).
  int merged = 0, merged_full_chains = 0;

  void add(const sim::FrameTruth& truth, const ChainMatch& chain) {
    bool swapped = false;
    for (int m = 0; m < kMarkerCount; ++m) {
      if (!chain.found(m)) continue;
      const double error = (chain.positions[static_cast<size_t>(m)] - truth.markers[static_cast<size_t>(m)]).norm();
      if (error > kSwapDistance) {
        swapped = true;
        continue;
      }
      marker.add(error);
    }
    swaps += swapped ? 1 : 0;
    if (truth.allVisible()) {
      ++eligible;
      full_chains += chain.full() && !swapped ? 1 : 0;
    } else if (truth.allDrawn()) {
      ++merged;
      merged_full_chains += chain.full() && !swapped ? 1 : 0;
    }
  }

  static double fraction(int part, int whole) {
    return whole > 0 ? static_cast<double>(part) / whole : 0.0;
  }
  double fullChainFraction() const { return fraction(full_chains, eligible); }
  double mergedFullChainFraction() const { return fraction(merged_full_chains, merged); }
};

/// Raw reconstruction of one frame against the truth: centroids, markers, chain, stage times.
struct ReconstructionScore {
  Rms centroid_px;
  ChainScore chain;
  Rms raw_tip;
  std::vector<double> segment_us, candidates_us, match_us, total_us;

  void add(const sim::FrameTruth& truth, const Reconstruction& r, const GloveModel& glove) {
    const StageTimes& t = r.times;
    segment_us.push_back(t.segment_us);
    candidates_us.push_back(t.candidates_us);
    match_us.push_back(t.match_us);
    total_us.push_back(t.segment_us + t.candidates_us + t.match_us);

    for (size_t c = 0; c < truth.visible.size(); ++c) {
      for (size_t m = 0; m < kMarkerCount; ++m) {
        if (!truth.visible[c][m]) continue;
        const double d2 = nearestBlobDistanceSquared(r.blobs[c], truth.projected_px[c][m]);
        if (d2 > kCentroidAssociationPx * kCentroidAssociationPx) continue;
        centroid_px.add(std::sqrt(d2));
      }
    }
    chain.add(truth, r.chain);
    if (r.chain.full()) {
      raw_tip.add((tipPose(glove, chainPoseFromMarkers(r.chain.positions)).translation() -
                   truth.T_world_tip.translation()).norm());
    }
  }

  void writeInto(AccuracyResult& result) const {
    result.centroid_rmse_px = centroid_px.value();
    result.centroid_samples = centroid_px.n;
    result.marker_rmse_mm = 1000.0 * chain.marker.value();
    result.marker_samples = chain.marker.n;
    result.identity_swaps = chain.swaps;
    result.eligible_frames = chain.eligible;
    result.full_chain_frames = chain.full_chains;
    result.full_chain_fraction = chain.fullChainFraction();
    result.raw_tip_rmse_mm = 1000.0 * raw_tip.value();
    result.raw_tip_samples = raw_tip.n;
    result.segment_us = percentiles(segment_us);
    result.candidates_us = percentiles(candidates_us);
    result.match_us = percentiles(match_us);
    result.reconstruct_us = percentiles(total_us);
  }
};

/// The tracker's output of one frame against the truth: pose, angles, prediction, gestures.
struct TrackingScore {
  static constexpr double kLongHorizon_s = 0.08;
  Rms tip, alpha, beta, predict, predict80, pointing, roll;
  int tracked = 0;
  std::vector<double> grabs_s, releases_s, pipeline_us;
  std::vector<FrameMeasurements> measurements;

  void add(const sim::FrameTruth& truth, const TrackStep& step, const Tracker& tracker,
           const sim::MotionScript& script, const GloveModel& true_glove,
           const GloveModel& believed_glove) {
    pipeline_us.push_back(step.filter_us);
    measurements.push_back(step.measurements);
    const double event_s = 1e-9 * static_cast<double>(step.grab.event.t_ns);
    if (step.grab.event.type == GrabEventType::kGrab) grabs_s.push_back(event_s);
    if (step.grab.event.type == GrabEventType::kRelease) releases_s.push_back(event_s);

    const FilterOutput& out = step.filter;
    if (out.state == TrackingState::kLost) return;
    const double tip_error = (out.tip.translation() - truth.T_world_tip.translation()).norm();
    tip.add(tip_error);
    alpha.add(radToDeg(out.pose.alpha - truth.pose.alpha));
    beta.add(radToDeg(out.pose.beta - truth.pose.beta));
    pointing.add(radToDeg(angleBetween(out.tip.linear().col(0), truth.T_world_tip.linear().col(0))));
    if (truth.pose.alpha + truth.pose.beta >= degToRad(20.0)) {
      roll.add(radToDeg(rotationError(truth.T_world_tip.linear(), out.tip.linear()).x()));
    }
    if (out.state != TrackingState::kTracking) return;
    tracked += tip_error <= kSwapDistance ? 1 : 0;
    auto true_tip_at = [&](double t_s) -> Vec3 { return tipPose(true_glove, script.sample(t_s).pose).translation(); };
    predict.add((out.predicted_tip.translation() - true_tip_at(1e-9 * static_cast<double>(out.predicted_t))).norm());
    const FilterState far = propagateState(tracker.filter().state(), kLongHorizon_s,
                                           tracker.filter().options().process.joint_model);
    predict80.add((tipPose(believed_glove, chainPose(far)).translation() -
                   true_tip_at(1e-9 * static_cast<double>(truth.t_ns) + kLongHorizon_s)).norm());
  }

  void writeInto(AccuracyResult& result, const sim::ScenarioSpec& spec,
                 const std::vector<sim::GrabInterval>& gestures) const {
    result.tip_rmse_mm = 1000.0 * tip.value();
    result.tip_samples = tip.n;
    result.alpha_rmse_deg = alpha.value();
    result.beta_rmse_deg = beta.value();
    result.pointing_rmse_deg = pointing.value();
    result.roll_rmse_deg = roll.value();
    result.roll_samples = roll.n;
    result.tracked_fraction = spec.frames > 0 ? static_cast<double>(tracked) / spec.frames : 0.0;
    result.predict_rmse_mm = 1000.0 * predict.value();
    result.predict80_rmse_mm = 1000.0 * predict80.value();
    result.ekf_step_pipeline_us = percentiles(pipeline_us);

    const double duration_s = spec.durationSeconds();
    const EventScore grab = scoreEvents(
        grabs_s, gestures, duration_s,
        [](const sim::GrabInterval& g) { return std::pair{g.start_s, g.stretch_start_s}; },
        [](const sim::GrabInterval& g) { return g.grabInstant(); });
    const EventScore release = scoreEvents(
        releases_s, gestures, duration_s,
        [](const sim::GrabInterval& g) { return std::pair{g.stretch_start_s, g.end_s + 0.3}; },
        [](const sim::GrabInterval& g) { return g.releaseInstant(); });
    result.grab_events = grab.detected;
    result.release_events = release.detected;
    result.true_grabs = grab.truths;
    result.grab_precision = grab.detected > 0 ? static_cast<double>(grab.matched) / grab.detected : kNan;
    result.grab_recall = grab.truths > 0 ? static_cast<double>(grab.matched) / grab.truths : kNan;
    result.grab_latency_frames = grab.matched > 0 ? grab.latency_sum_s / grab.matched * spec.fps : kNan;
    result.release_latency_frames =
        release.matched > 0 ? release.latency_sum_s / release.matched * spec.fps : kNan;
  }
};

/// FingerFilter::step() on recorded measurements in a loop of its own (warm caches).
Percentiles replayFilterSteps(const std::vector<FrameMeasurements>& measurements,
                              const GloveModel& glove, const Rig& rig, const FilterOptions& options) {
  FingerFilter replay(glove, rig, options);
  std::vector<double> step_us;
  step_us.reserve(measurements.size());
  for (const FrameMeasurements& frame : measurements) {
    const auto start = std::chrono::steady_clock::now();
    replay.step(frame);
    step_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count());
  }
  return percentiles(std::move(step_us));
}

}  // namespace

AccuracyResult runAccuracy(const AccuracyRun& run, const sim::SimRigOptions& rig_options,
                           const TrackerOptions& options) {
  sim::ScenarioSpec spec = run.scenario;
  if (run.frames > 0) spec.frames = run.frames;
  const GloveModel true_glove;
  sim::Simulator simulator(sim::makeRig(rig_options), true_glove, spec);
  const Rig believed_rig = perturbedRig(simulator.rig(), run.perturbation);
  const GloveModel believed_glove = perturbedGlove(true_glove, run.perturbation);
  Reconstructor reconstructor(believed_rig, believed_glove, options.reconstruction);
  Tracker tracker(believed_rig, believed_glove, options);

  AccuracyResult result;
  result.name = run.name.empty() ? spec.name : run.name;
  result.frames = spec.frames;
  result.fps = spec.fps;
  result.exposure_s = spec.exposure_s;
  result.predict_horizon_s = options.filter.prediction_horizon_s;

  std::vector<Image> images;
  std::vector<ImageView> views;
  sim::FrameTruth truth;
  Reconstruction reconstruction;
  ReconstructionScore raw;
  ChainScore prior_chain;
  TrackingScore tracking;
  tracking.measurements.reserve(static_cast<size_t>(spec.frames));
  double render_ms = 0.0;
  for (int index = 0; index < spec.frames; ++index) {
    const auto render_start = std::chrono::steady_clock::now();
    simulator.render(index, images, truth);
    render_ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() -
                                                           render_start).count();
    views.clear();
    for (const Image& image : images) views.push_back(image.view());
    // The raw reconstruction runs without a prior; the tracker on the same frames with its own.
    reconstructor.process(views, std::nullopt, reconstruction);
    raw.add(truth, reconstruction, believed_glove);
    const TrackStep& step = tracker.process(truth.t_ns, views);
    prior_chain.add(truth, step.reconstruction.chain);
    tracking.add(truth, step, tracker, simulator.script(), true_glove, believed_glove);
  }
  result.render_ms_mean = spec.frames > 0 ? render_ms / spec.frames : 0.0;
  raw.writeInto(result);
  result.prior_full_chain_frames = prior_chain.full_chains;
  result.prior_full_chain_fraction = prior_chain.fullChainFraction();
  result.prior_identity_swaps = prior_chain.swaps;
  result.merged_frames = prior_chain.merged;
  result.merged_full_chain_fraction = raw.chain.mergedFullChainFraction();
  result.prior_merged_full_chain_fraction = prior_chain.mergedFullChainFraction();
  tracking.writeInto(result, spec, simulator.script().grabs());
  result.ekf_step_us =
      replayFilterSteps(tracking.measurements, believed_glove, believed_rig, options.filter);
  return result;
}

AccuracyResult runNees(const std::string& scenario, int runs, int frames,
                       const sim::SimRigOptions& rig_options, const TrackerOptions& options,
                       std::uint64_t first_seed) {
  AccuracyResult result;
  result.name = scenario + "_nees";
  result.nees_runs = runs;
  double pos_sum = 0.0, rot_sum = 0.0;
  long samples = 0;
  const GloveModel glove;
  std::vector<Image> images;
  std::vector<ImageView> views;
  sim::FrameTruth truth;
  for (int run = 0; run < runs; ++run) {
    sim::ScenarioSpec spec = sim::scenarioByName(scenario);
    spec.frames = frames;
    spec.seed = first_seed + static_cast<std::uint64_t>(run);
    sim::Simulator simulator(sim::makeRig(rig_options), glove, spec);
    Tracker tracker(simulator.rig(), glove, options);
    for (int index = 0; index < frames; ++index) {
      simulator.render(index, images, truth);
      views.clear();
      for (const Image& image : images) views.push_back(image.view());
      const FilterOutput& out = tracker.process(truth.t_ns, views).filter;
      if (out.state != TrackingState::kTracking) continue;
      const Vec3 e = out.tip.translation() - truth.T_world_tip.translation();
      pos_sum += e.dot(out.tip_position_covariance.ldlt().solve(e));
      const Vec3 d = rotationError(out.pose.T_world_base.linear(), truth.pose.T_world_base.linear());
      rot_sum += d.dot(out.orientation_covariance.ldlt().solve(d));
      ++samples;
    }
    result.frames += frames;
  }
  result.nees_pos_mean = samples > 0 ? pos_sum / static_cast<double>(samples) : kNan;
  result.nees_rot_mean = samples > 0 ? rot_sum / static_cast<double>(samples) : kNan;
  // The mean over `runs` independent runs of a 3-dof NEES lies in chi2(3·runs)/runs with 95 %.
  result.nees_band_low = chiSquareQuantile(0.025, 3 * runs) / runs;
  result.nees_band_high = chiSquareQuantile(0.975, 3 * runs) / runs;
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
        {"prior_full_chain_fraction", number(r.prior_full_chain_fraction)},
        {"prior_identity_swaps", std::to_string(r.prior_identity_swaps)},
        {"merged_frames", std::to_string(r.merged_frames)},
        {"merged_full_chain_fraction", number(r.merged_full_chain_fraction)},
        {"prior_merged_full_chain_fraction", number(r.prior_merged_full_chain_fraction)},
        {"segment_p50_us", number(r.segment_us.p50)},
        {"segment_p99_us", number(r.segment_us.p99)},
        {"candidates_p50_us", number(r.candidates_us.p50)},
        {"candidates_p99_us", number(r.candidates_us.p99)},
        {"match_p50_us", number(r.match_us.p50)},
        {"match_p99_us", number(r.match_us.p99)},
        {"reconstruct_p50_us", number(r.reconstruct_us.p50)},
        {"reconstruct_p99_us", number(r.reconstruct_us.p99)},
        {"render_ms_mean", number(r.render_ms_mean)},
        {"tip_rmse_mm", number(r.tip_rmse_mm)},
        {"raw_tip_rmse_mm", number(r.raw_tip_rmse_mm)},
        {"alpha_rmse_deg", number(r.alpha_rmse_deg)},
        {"beta_rmse_deg", number(r.beta_rmse_deg)},
        {"tracked_fraction", number(r.tracked_fraction)},
        {"predict_horizon_s", number(r.predict_horizon_s)},
        {"predict_rmse_mm", number(r.predict_rmse_mm)},
        {"predict80_rmse_mm", number(r.predict80_rmse_mm)},
        {"pointing_rmse_deg", number(r.pointing_rmse_deg)},
        {"roll_rmse_deg", number(r.roll_rmse_deg)},
        {"grab_events", std::to_string(r.grab_events)},
        {"release_events", std::to_string(r.release_events)},
        {"true_grabs", std::to_string(r.true_grabs)},
        {"grab_precision", number(r.grab_precision)},
        {"grab_recall", number(r.grab_recall)},
        {"grab_latency_frames", number(r.grab_latency_frames)},
        {"grab_latency_ms", number(r.grab_latency_frames / r.fps * 1e3)},
        {"release_latency_frames", number(r.release_latency_frames)},
        {"ekf_step_p50_us", number(r.ekf_step_us.p50)},
        {"ekf_step_p99_us", number(r.ekf_step_us.p99)},
        {"ekf_step_pipeline_p50_us", number(r.ekf_step_pipeline_us.p50)},
        {"ekf_step_pipeline_p99_us", number(r.ekf_step_pipeline_us.p99)},
        {"nees_pos_mean", number(r.nees_pos_mean)},
        {"nees_rot_mean", number(r.nees_rot_mean)},
        {"nees_runs", std::to_string(r.nees_runs)},
        {"nees_band_low", number(r.nees_band_low)},
        {"nees_band_high", number(r.nees_band_high)},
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
      "full chain / swaps with prior | segment p50/p99 µs | candidates p50/p99 µs | "
      "match p50/p99 µs |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|\n";
  char line[512];
  for (const AccuracyResult& r : results) {
    if (r.nees_runs > 0) continue;
    std::snprintf(line, sizeof line,
                  "| %s | %d | %d | %.4f | %.4f | %.5f | %d | %.5f / %d | %.0f / %.0f | %.1f / %.1f | "
                  "%.1f / %.1f |\n",
                  r.name.c_str(), r.frames, r.eligible_frames, r.centroid_rmse_px, r.marker_rmse_mm,
                  r.full_chain_fraction, r.identity_swaps, r.prior_full_chain_fraction,
                  r.prior_identity_swaps, r.segment_us.p50, r.segment_us.p99,
                  r.candidates_us.p50, r.candidates_us.p99, r.match_us.p50, r.match_us.p99);
    table += line;
  }
  return table;
}

std::string trackingTable(const std::vector<AccuracyResult>& results) {
  std::string table =
      "| scenario | tip RMSE mm | raw tip RMSE mm | α / β RMSE ° | pointing / roll RMSE ° | "
      "tracked | predict 50 / 80 ms RMSE mm | grabs (true) | precision / recall | grab / release "
      "latency frames | EKF step p50/p99 µs (in pipeline) |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|\n";
  char line[640];
  for (const AccuracyResult& r : results) {
    if (r.nees_runs > 0) continue;
    std::snprintf(line, sizeof line,
                  "| %s | %.3f | %.3f | %.2f / %.2f | %.2f / %.2f | %.4f | %.2f / %.2f | %d (%d) | "
                  "%.2f / %.2f | %.1f / %.1f | %.1f / %.1f (%.1f / %.1f) |\n",
                  r.name.c_str(), r.tip_rmse_mm, r.raw_tip_rmse_mm, r.alpha_rmse_deg,
                  r.beta_rmse_deg, r.pointing_rmse_deg, r.roll_rmse_deg, r.tracked_fraction,
                  r.predict_rmse_mm, r.predict80_rmse_mm, r.grab_events, r.true_grabs,
                  r.grab_precision, r.grab_recall, r.grab_latency_frames, r.release_latency_frames,
                  r.ekf_step_us.p50, r.ekf_step_us.p99, r.ekf_step_pipeline_us.p50,
                  r.ekf_step_pipeline_us.p99);
    table += line;
  }
  for (const AccuracyResult& r : results) {
    if (r.nees_runs == 0) continue;
    std::snprintf(line, sizeof line,
                  "\nNEES over %d seeded runs (%d frames in all): position %.3f, orientation %.3f; "
                  "95 %% band for the mean of %d runs of 3 dof: [%.3f, %.3f].\n",
                  r.nees_runs, r.frames, r.nees_pos_mean, r.nees_rot_mean, r.nees_runs,
                  r.nees_band_low, r.nees_band_high);
    table += line;
  }
  return table;
}

}  // namespace fingertrack::evaluation
