#include "fingertrack/pipeline/reconstruction.hpp"

#include <array>
#include <cmath>

#include <gtest/gtest.h>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/simulator.hpp"

namespace fingertrack {
namespace {

Rig twoCameraRig() {
  RigCamera a, b;
  b.T_world_cam.translation() = Vec3(0.3, 0, 0);
  return Rig({a, b});
}

TEST(Reconstructor, InvalidOptionsNameTheirStage) {
  ReconstructionOptions options;
  options.segment.threshold = 300;
  try {
    Reconstructor(twoCameraRig(), GloveModel{}, options);
    FAIL() << "accepted threshold 300";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "segment.threshold");
    EXPECT_EQ(e.value(), "300");
  }
}

TEST(Reconstructor, EmptyImagesGiveNoBlobsAndNoChain) {
  Reconstructor reconstructor(twoCameraRig(), GloveModel{});
  const Image black(1280, 1024, 0);
  const std::vector<ImageView> views{black.view(), black.view()};
  Reconstruction out;
  reconstructor.process(views, std::nullopt, out);
  ASSERT_EQ(out.blobs.size(), 2u);
  EXPECT_TRUE(out.blobs[0].empty());
  EXPECT_TRUE(out.candidates.empty());
  EXPECT_EQ(out.chain.foundCount(), 0);
}


/// A prior as the filter would give it: every marker predicted, `offset` away from the truth.
MarkerPrior priorNear(const MarkerSet& truth, const Vec3& offset) {
  MarkerPrior prior;
  for (size_t k = 0; k < truth.size(); ++k) prior.positions[k] = truth[k] + offset;
  prior.valid = {true, true, true, true};
  return prior;
}

bool sameChain(const ChainMatch& a, const ChainMatch& b) {
  for (int k = 0; k < kMarkerCount; ++k) {
    if (a.found(k) != b.found(k)) return false;
    if (a.found(k) && a.positions[static_cast<size_t>(k)] != b.positions[static_cast<size_t>(k)]) return false;
  }
  return true;
}

/// clutter50 frames rendered on demand, for reconstructors with different options.
struct Clutter50Frames {
  explicit Clutter50Frames(int frames) : simulator(sim::makeRig(), GloveModel{}, spec(frames)) {}
  static sim::ScenarioSpec spec(int frames) {
    sim::ScenarioSpec s = sim::scenarioByName("clutter50");
    s.frames = frames;
    return s;
  }
  Reconstructor reconstructor(const ReconstructionOptions& options) const {
    return Reconstructor(simulator.rig(), GloveModel{}, options);
  }
  const std::vector<ImageView>& render(int index) {
    simulator.render(index, images, truth);
    views.clear();
    for (const Image& image : images) views.push_back(image.view());
    return views;
  }

  sim::Simulator simulator;
  std::vector<Image> images;
  std::vector<ImageView> views;
  sim::FrameTruth truth;
};

// The gates around the prior's reprojections are wide enough that the matcher, which only takes
// candidates within prior_gate of a predicted marker, finds exactly the chain of the full search;
// the full search is what runs without a prior.
TEST(Reconstructor, CandidatesNearThePriorGiveTheChainOfTheFullSearch) {
  constexpr int kFrames = 40;
  Clutter50Frames frames(kFrames);
  ReconstructionOptions full_search;
  full_search.gate_candidates_by_prior = false;
  ReconstructionOptions gated_only;
  gated_only.near_prior_relaxation = 1.0;
  Reconstructor reference = frames.reconstructor(full_search);
  Reconstructor gated = frames.reconstructor(gated_only);
  const sim::FrameTruth& truth = frames.truth;
  Reconstruction a, b;
  int full = 0, near_prior = 0;
  size_t candidates_all = 0, candidates_near = 0;
  // Every pairing in the band: the full search itself keeps only those in focus.
  const StereoPairGeometry pair(reference.rig(), 0, 1);
  StereoScratch scratch;
  std::vector<StereoCandidate> every_pairing;
  for (int i = 0; i < kFrames; ++i) {
    const std::vector<ImageView>& views = frames.render(i);
    // Offsets up to most of the matcher's 15 mm gate, and one far outside it.
    const Vec3 offset = (i % 4 == 3 ? 0.03 : 0.004 * (i % 4)) * Vec3(1.0, -0.5, 0.3).normalized();
    const MarkerPrior prior = priorNear(truth.markers, offset);
    reference.process(views, prior, a);
    gated.process(views, prior, b);
    EXPECT_TRUE(sameChain(a.chain, b.chain)) << "frame " << i;
    full += b.chain.full() ? 1 : 0;
    if (b.candidates_near_prior) {
      ++near_prior;
      candidates_near += b.candidates.size();
      findStereoCandidates(pair, a.points[0], a.points[1], EpipolarOptions{}, scratch, every_pairing);
      candidates_all += every_pairing.size();
    }
    EXPECT_FALSE(a.candidates_near_prior);
    reference.process(views, std::nullopt, a);
    gated.process(views, std::nullopt, b);
    EXPECT_FALSE(b.candidates_near_prior);
    EXPECT_EQ(a.candidates.size(), b.candidates.size());
    EXPECT_TRUE(sameChain(a.chain, b.chain)) << "frame " << i << " without a prior";
  }
  EXPECT_GT(full, kFrames / 2);
  EXPECT_GT(near_prior, kFrames / 2);
  EXPECT_LT(3 * candidates_near, candidates_all) << "the gates must leave most of the clutter out";
}

TEST(Reconstructor, PriorGateCoversTheMatcherGateAndNeedsEveryMarker) {
  sim::ScenarioSpec spec = sim::scenarioByName("static");
  spec.frames = 1;
  const sim::Simulator simulator(sim::makeRig(), GloveModel{}, spec);
  const Reconstructor reconstructor(simulator.rig(), GloveModel{});
  const sim::FrameTruth truth = simulator.truth(0);
  MarkerPrior prior = priorNear(truth.markers, Vec3::Zero());
  const std::optional<double> gate_px = reconstructor.priorGatePx(prior, EpipolarOptions{});
  ASSERT_TRUE(gate_px.has_value());
  // A point prior_gate away from a predicted marker, in any direction, projects inside the gate.
  const double gate_m = reconstructor.options().matcher.prior_gate;
  for (int k = 0; k < kMarkerCount; ++k) {
    for (const Vec3& direction : std::array<Vec3, 4>{Vec3::UnitX(), Vec3::UnitY(), Vec3::UnitZ(), Vec3(1, 1, 1).normalized()}) {
      for (CameraIndex c = 0; c < 2; ++c) {
        const Vec3& p = truth.markers[static_cast<size_t>(k)];
        const auto centre = simulator.rig().project(c, p);
        const auto moved = simulator.rig().project(c, p + gate_m * direction);
        ASSERT_TRUE(centre && moved);
        EXPECT_LT((*moved - *centre).norm(), *gate_px);
      }
    }
  }
  prior.valid[2] = false;
  EXPECT_FALSE(reconstructor.priorGatePx(prior, EpipolarOptions{}).has_value());
  prior = priorNear(truth.markers, Vec3::Zero());
  prior.positions[1].x() = std::nan("");
  EXPECT_FALSE(reconstructor.priorGatePx(prior, EpipolarOptions{}).has_value());
}

TEST(Reconstructor, TwoCoreSegmentationGivesTheSameBlobsAndChains) {
  constexpr int kFrames = 30;
  Clutter50Frames frames(kFrames);
  ReconstructionOptions two_cores;
  two_cores.segment_on_two_cores = true;
  Reconstructor one = frames.reconstructor({});
  Reconstructor two = frames.reconstructor(two_cores);
  Reconstruction a, b;
  int full = 0;
  for (int i = 0; i < kFrames; ++i) {
    const std::vector<ImageView>& views = frames.render(i);
    one.process(views, std::nullopt, a);
    two.process(views, std::nullopt, b);
    ASSERT_EQ(a.blobs.size(), b.blobs.size());
    for (size_t c = 0; c < a.blobs.size(); ++c) {
      ASSERT_EQ(a.blobs[c].size(), b.blobs[c].size()) << "frame " << i;
      for (size_t k = 0; k < a.blobs[c].size(); ++k) {
        EXPECT_EQ(a.blobs[c][k].centroid_px, b.blobs[c][k].centroid_px) << "frame " << i;
      }
    }
    EXPECT_TRUE(sameChain(a.chain, b.chain)) << "frame " << i;
    full += b.chain.full() ? 1 : 0;
  }
  EXPECT_GT(full, kFrames / 2);
}

// A glint merged with a marker pulls its centroid out of the epipolar band: the widened search
// near the prior still identifies the chain there, without taking a wrong blob.
TEST(Reconstructor, WidenedSearchNearThePriorIdentifiesMarkersMergedWithGlints) {
  constexpr int kFrames = 2000;
  Clutter50Frames frames(kFrames);
  ReconstructionOptions strict;
  strict.near_prior_relaxation = 1.0;
  Reconstructor strict_search = frames.reconstructor(strict);
  Reconstructor widened = frames.reconstructor({});
  const sim::FrameTruth& truth = frames.truth;
  Reconstruction a, b;
  int merged = 0, strict_full = 0, widened_full = 0, unmeasurable = 0;
  for (int i = 0; i < kFrames; ++i) {
    const sim::FrameTruth peek = frames.simulator.truth(i);
    if (peek.allVisible() || !peek.allDrawn()) continue;
    ++merged;
    const std::vector<ImageView>& views = frames.render(i);
    const MarkerPrior prior = priorNear(truth.markers, Vec3(0.0005, 0.0, 0.0));
    strict_search.process(views, prior, a);
    widened.process(views, prior, b);
    strict_full += a.chain.full() ? 1 : 0;
    widened_full += b.chain.full() ? 1 : 0;
    for (int k = 0; k < kMarkerCount; ++k) {
      EXPECT_TRUE(a.measurable[static_cast<size_t>(k)]) << "the normal search measures all it finds";
      unmeasurable += b.measurable[static_cast<size_t>(k)] ? 0 : 1;
      if (!b.chain.found(k)) continue;
      EXPECT_LT((b.chain.positions[static_cast<size_t>(k)] - truth.markers[static_cast<size_t>(k)]).norm(), 0.005)
          << "frame " << i << " marker " << k;
    }
  }
  ASSERT_GT(merged, 100) << "clutter50 must merge glints with markers";
  EXPECT_LT(strict_full, merged) << "no merged frame needs the widened search: the test shows nothing";
  EXPECT_EQ(widened_full, merged);
  EXPECT_GT(unmeasurable, 0) << "the pulled centroids must be marked unmeasurable";
}

}  // namespace
}  // namespace fingertrack
