#include "fingertrack/pipeline/reconstruction.hpp"

#include <gtest/gtest.h>

#include "fingertrack/core/input_error.hpp"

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

}  // namespace
}  // namespace fingertrack
