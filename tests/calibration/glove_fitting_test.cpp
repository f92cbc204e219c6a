#include "fingertrack/calibration/glove_fitting.hpp"

#include <gtest/gtest.h>

#include "../support/temp_dir.hpp"
#include "fingertrack/calibration/ball_simulation.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/sim_rig.hpp"

namespace fingertrack::calibration {
namespace {

/// A user's glove that differs from the shipped one (config/glove.yaml) by millimetres.
GloveModel usersGlove() {
  GloveModel glove;
  glove.link_lengths = {0.047, 0.0285, 0.0215};
  glove.tip_offset = Vec3(0.005, 0.0085, 0.001);
  return glove;
}

struct Fitting {
  Rig rig = sim::makeRig();
  GloveModel truth = usersGlove();
  Vec3 pivot{0.05, -0.03, 0.0};
  SimulatedBallCapture moving, pivoting;

  explicit Fitting(double outlier_fraction = 0.1) {
    BallCaptureOptions options;
    options.frames = 300;
    options.outlier_fraction = outlier_fraction;
    moving = simulateGloveCapture(rig, truth, options);
    options.frames = 200;
    options.seed = 7;
    pivoting = simulatePivotCapture(rig, truth, pivot, options);
  }
};

TEST(GloveFitting, MeasuresTheUsersLinkLengthsAndHotSpot) {
  const Fitting f;
  const GloveFit fit = fitGlove(f.rig, GloveModel{}, f.moving.capture.frames, f.pivoting.capture.frames);
  std::printf("%s", formatGloveFit(fit).c_str());
  for (size_t link = 0; link < 3; ++link) {
    EXPECT_NEAR(fit.glove.link_lengths[link], f.truth.link_lengths[link], 1e-4) << "link " << link;
    EXPECT_LT(fit.link_sigma_m[link], 5e-5);
  }
  EXPECT_LT((fit.glove.tip_offset - f.truth.tip_offset).norm(), 3e-4);
  EXPECT_LT((fit.pivot_world - f.pivot).norm(), 3e-4);
  EXPECT_LT(fit.pivot_rms_m, 5e-4);
  EXPECT_GE(fit.pivot_frames, 100);
  // What the nominal glove does not measure is kept.
  EXPECT_EQ(fit.glove.glove_id, GloveModel{}.glove_id);
  EXPECT_DOUBLE_EQ(fit.glove.ball_diameter, GloveModel{}.ball_diameter);
}

TEST(GloveFitting, WritesAGloveFileTheTrackerLoads) {
  const Fitting f;
  const GloveFit fit = fitGlove(f.rig, GloveModel{}, f.moving.capture.frames, f.pivoting.capture.frames);
  const std::string path = (test::freshDir("glove_fitting") / "glove.yaml").string();
  saveGlove(path, fit.glove);
  const GloveModel loaded = loadGlove(path);
  for (size_t link = 0; link < 3; ++link) EXPECT_NEAR(loaded.link_lengths[link], fit.glove.link_lengths[link], 1e-6);
  EXPECT_LT((loaded.tip_offset - fit.glove.tip_offset).norm(), 1e-6);
}

std::string refusalKey(const Fitting& f, std::span<const BlobFrame> moving, std::span<const BlobFrame> pivot) {
  try {
    fitGlove(f.rig, GloveModel{}, moving, pivot);
  } catch (const InputError& error) {
    std::printf("refused: %s\n", error.what());
    EXPECT_EQ(std::string(error.what()).find('\n'), std::string::npos);
    return error.key();
  }
  return "accepted";
}

TEST(GloveFitting, RefusesAPivotWhoseTipSlid) {
  Fitting f(0.0);
  // The same poses, but the hot spot wanders over 2 cm instead of staying on one point.
  BallCaptureOptions options;
  options.frames = 200;
  options.seed = 7;
  options.box_min = Vec3(-0.02, -0.02, 0.05);
  options.box_max = Vec3(0.02, 0.02, 0.1);
  const SimulatedBallCapture sliding = simulateGloveCapture(f.rig, f.truth, options);
  EXPECT_EQ(refusalKey(f, f.moving.capture.frames, sliding.capture.frames), "pivot rms_mm");
}

TEST(GloveFitting, RefusesAPivotWithoutRotation) {
  Fitting f(0.0);
  std::vector<BlobFrame> still(60, f.pivoting.capture.frames.front());
  EXPECT_EQ(refusalKey(f, f.moving.capture.frames, still), "pivot conditioning");
}

TEST(GloveFitting, RefusesACaptureOneCameraDoesNotSee) {
  Fitting f(0.0);
  std::vector<BlobFrame> blind = f.pivoting.capture.frames;
  for (BlobFrame& frame : blind) frame.blobs[0].clear();
  EXPECT_EQ(refusalKey(f, f.moving.capture.frames, blind), "glove camera 0");
}

}  // namespace
}  // namespace fingertrack::calibration
