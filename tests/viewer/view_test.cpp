#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "fingertrack/model/glove.hpp"
#include "fingertrack/sim/sim_rig.hpp"
#include "fingertrack/viewer/view.hpp"

namespace fingertrack::viewer {
namespace {

cv::Vec3b colourOf(const cv::Scalar& s) {
  return {static_cast<std::uint8_t>(s[0]), static_cast<std::uint8_t>(s[1]), static_cast<std::uint8_t>(s[2])};
}

cv::Vec3b at(const cv::Mat& view, const cv::Point2d& p) { return view.at<cv::Vec3b>(cvRound(p.y), cvRound(p.x)); }

/// Whether a pixel of `colour` lies within `radius` view pixels of p.
bool colourNear(const cv::Mat& view, const cv::Point2d& p, const cv::Scalar& colour, int radius) {
  for (int dy = -radius; dy <= radius; ++dy)
    for (int dx = -radius; dx <= radius; ++dx) {
      const cv::Point q(cvRound(p.x) + dx, cvRound(p.y) + dy);
      if (q.x >= 0 && q.y >= 0 && q.x < view.cols && q.y < view.rows && view.at<cv::Vec3b>(q) == colourOf(colour))
        return true;
    }
  return false;
}

/// Distance from q to the polyline.
double distanceToCurve(const std::vector<Vec2>& curve, const Vec2& q) {
  double best = 1e300;
  for (std::size_t i = 0; i + 1 < curve.size(); ++i) {
    const Vec2 d = curve[i + 1] - curve[i];
    const double t = std::clamp((q - curve[i]).dot(d) / d.squaredNorm(), 0.0, 1.0);
    best = std::min(best, (curve[i] + t * d - q).norm());
  }
  return best;
}

/// A debug image of the simulated rig's camera with a constant grey and the given centroids.
debug_image_t debugImage(const Rig& rig, CameraIndex camera, std::int64_t sequence, int downsample,
                         const std::vector<Vec2>& blobs, std::uint8_t grey = 40) {
  debug_image_t image{};
  image.sequence = sequence;
  image.camera = camera;
  image.downsample = downsample;
  image.width = rig.camera(camera).model.width() / downsample;
  image.height = rig.camera(camera).model.height() / downsample;
  image.data_size = image.width * image.height;
  image.data.assign(static_cast<std::size_t>(image.data_size), grey);
  image.blob_count = static_cast<int>(blobs.size());
  for (const Vec2& b : blobs) {
    image.blob_u_px.push_back(static_cast<float>(b.x()));
    image.blob_v_px.push_back(static_cast<float>(b.y()));
  }
  return image;
}

pose_t poseOf(const GloveModel& glove, const ChainPose& chain, std::int64_t sequence) {
  pose_t pose{};
  pose.sequence = sequence;
  pose.tracking_state = pose_t::TRACKING;
  const auto markers = markerPositions(glove, chain);
  for (int m = 0; m < kMarkerCount; ++m)
    for (int k = 0; k < 3; ++k) pose.markers[m][k] = markers[static_cast<std::size_t>(m)][k];
  const Vec3 tip = tipPose(glove, chain).translation();
  for (int k = 0; k < 3; ++k) pose.tip_position[k] = tip[k];
  pose.alpha = chain.alpha;
  return pose;
}

ChainPose handOverTable() {
  ChainPose chain;
  chain.T_world_base.translation() = Vec3(-0.06, 0.02, 0.17);
  chain.T_world_base.linear() = Eigen::AngleAxisd(degToRad(20.0), Vec3::UnitY()).toRotationMatrix();
  chain.alpha = degToRad(30.0);
  chain.beta = degToRad(20.0);
  return chain;
}

TEST(ViewerPanel, CameraPixelToViewPixel) {
  PanelLayout panel;
  panel.downsample = 4;
  panel.zoom = 2;
  panel.origin = {100, 0};
  // Camera pixels 0..3 average into debug pixel 0, whose centre is camera u = 1.5; it is drawn
  // as view pixels 100..101, whose centre is 100.5.
  EXPECT_DOUBLE_EQ(panel.toView(Vec2(1.5, 1.5)).x, 100.5);
  EXPECT_DOUBLE_EQ(panel.toView(Vec2(1.5, 1.5)).y, 0.5);
  EXPECT_DOUBLE_EQ(panel.toView(Vec2(5.5, 9.5)).x, 102.5);
  EXPECT_DOUBLE_EQ(panel.toView(Vec2(5.5, 9.5)).y, 4.5);
  const Vec2 back = panel.toCamera(panel.toView(Vec2(123.25, 45.5)));
  EXPECT_NEAR(back.x(), 123.25, 1e-12);
  EXPECT_NEAR(back.y(), 45.5, 1e-12);
}

TEST(ViewerDraw, BlobShowsTheBlobColourAtItsPixel) {
  cv::Mat view(100, 100, CV_8UC3, cv::Scalar(10, 10, 10));
  drawBlob(view, {37.0, 61.0}, false);
  EXPECT_EQ(view.at<cv::Vec3b>(61, 37), colourOf(kBlobColour));
  EXPECT_EQ(view.at<cv::Vec3b>(61, 37 + 5), colourOf(kBlobColour));  // on the ring
  EXPECT_EQ(view.at<cv::Vec3b>(61, 37 + 3), cv::Vec3b(10, 10, 10));  // between dot and ring
  EXPECT_EQ(view.at<cv::Vec3b>(20, 20), cv::Vec3b(10, 10, 10));
  drawBlob(view, {70.0, 20.0}, true);
  EXPECT_EQ(view.at<cv::Vec3b>(20, 70), colourOf(kSelectedBlobColour));
}

TEST(ViewerEpipolar, CurvePassesThroughTheTrueCorrespondingPoint) {
  const Rig rig = sim::makeRig();  // with the simulator's lens distortion
  for (const Vec3& p_world : {Vec3(0.0, 0.0, 0.1), Vec3(-0.2, 0.15, 0.3), Vec3(0.25, -0.2, 0.02)}) {
    const Vec2 in_0 = *rig.project(0, p_world);
    const Vec2 in_1 = *rig.project(1, p_world);
    const std::vector<Vec2> curve = epipolarCurve(rig, 0, in_0, 1);
    ASSERT_GT(curve.size(), 10u);
    EXPECT_LT(distanceToCurve(curve, in_1), 0.05) << p_world.transpose();
    // And the other way round.
    EXPECT_LT(distanceToCurve(epipolarCurve(rig, 1, in_1, 0), in_0), 0.05) << p_world.transpose();
    // A point 5 cm beside the ray is not on it.
    const Vec2 beside = *rig.project(1, p_world + Vec3(0.0, 0.0, 0.05));
    EXPECT_GT(distanceToCurve(curve, beside), 5.0);
  }
}

class ViewerCompose : public ::testing::Test {
 protected:
  void SetUp() override {
    chain_ = handOverTable();
    for (CameraIndex c = 0; c < 2; ++c) {
      std::vector<Vec2> blobs;
      for (const Vec3& marker : markerPositions(glove_, chain_)) blobs.push_back(*rig_.project(c, marker));
      blobs_.push_back(blobs);
    }
  }
  void feed(ViewerState& state) const {
    for (CameraIndex c = 0; c < 2; ++c)
      state.addDebugImage(debugImage(rig_, c, 7, 4, blobs_[static_cast<std::size_t>(c)]));
    state.addPose(poseOf(glove_, chain_, 7), 1'000'000'000, 0);
  }

  Rig rig_ = sim::makeRig();
  GloveModel glove_;
  ChainPose chain_;
  std::vector<std::vector<Vec2>> blobs_;
};

TEST_F(ViewerCompose, BlobsChainAndEpipolarCurveWhereTheGeometrySays) {
  ViewerState state;
  feed(state);
  ASSERT_EQ(state.completeImageSequence(), 7);
  const Selection selection{0, 2};  // p2's blob in camera 0
  const cv::Mat view = composeView(state, &rig_, selection, 1'000'000'000);
  const std::vector<PanelLayout> panels = panelLayouts(state);
  ASSERT_EQ(panels.size(), 2u);
  EXPECT_EQ(panels[1].origin.x, 320 * 2 + ViewOptions{}.gap_px);
  for (CameraIndex c = 0; c < 2; ++c) {
    const PanelLayout& panel = panels[static_cast<std::size_t>(c)];
    const auto markers = markerPositions(glove_, chain_);
    for (int m = 0; m < kMarkerCount; ++m) {
      const cv::Point2d centre = panel.toView(blobs_[static_cast<std::size_t>(c)][static_cast<std::size_t>(m)]);
      const bool selected = c == selection.camera && m == selection.blob;
      EXPECT_EQ(at(view, centre), colourOf(selected ? kSelectedBlobColour : kBlobColour)) << c << " p" << m;
      // The chain's ring around the projected marker.
      EXPECT_TRUE(colourNear(view, centre + cv::Point2d(8.0, 0.0), kChainColour, 1)) << c << " p" << m;
    }
    // The chain segments p0–p1 … p2–p3: their midpoints are drawn.
    for (int m = 0; m + 1 < kMarkerCount; ++m) {
      const Vec2 mid = 0.5 * (*rig_.project(c, markers[static_cast<std::size_t>(m)]) +
                              *rig_.project(c, markers[static_cast<std::size_t>(m) + 1]));
      EXPECT_TRUE(colourNear(view, panel.toView(mid), kChainColour, 1)) << c << " segment " << m;
    }
  }
  // The epipolar curve of camera 0's p2 runs through camera 1's p2 (just outside its blob ring).
  const Vec2 p2_in_1 = blobs_[1][2];
  const std::vector<Vec2> curve = epipolarCurve(rig_, 0, blobs_[0][2], 1);
  Vec2 away = p2_in_1;
  for (const Vec2& q : curve)
    if (std::abs((panels[1].toView(q) - panels[1].toView(p2_in_1)).x) > 12 &&
        std::abs((panels[1].toView(q) - panels[1].toView(p2_in_1)).x) < 20) {
      away = q;
      break;
    }
  ASSERT_NE(away, p2_in_1);
  EXPECT_TRUE(colourNear(view, panels[1].toView(away), kEpipolarColour, 1));
  // The magnifier row under each panel repeats the glove's overlays, zoom² times the pixels.
  const ViewOptions options;
  for (CameraIndex c = 0; c < 2; ++c) {
    const PanelLayout& panel = panels[static_cast<std::size_t>(c)];
    const cv::Rect in_panel(panel.origin, panel.size);
    const cv::Rect in_magnifier(panel.origin.x, panel.size.height, panel.size.width, options.magnifierRowPx());
    for (const cv::Scalar& colour : {kBlobColour, kChainColour}) {
      cv::Mat panel_mask, magnifier_mask;
      cv::inRange(view(in_panel), colour, colour, panel_mask);
      cv::inRange(view(in_magnifier), colour, colour, magnifier_mask);
      EXPECT_GT(cv::countNonZero(panel_mask), 20) << c;
      EXPECT_EQ(cv::countNonZero(magnifier_mask), options.magnifier_zoom * options.magnifier_zoom * cv::countNonZero(panel_mask))
          << c;
    }
  }
  // Away from every overlay, the image itself (grey 40, zoomed).
  EXPECT_EQ(view.at<cv::Vec3b>(3, 3), cv::Vec3b(40, 40, 40));
}

TEST_F(ViewerCompose, NoChainWithoutCalibrationOrForALostPose) {
  ViewerState state;
  feed(state);
  const std::vector<PanelLayout> panels = panelLayouts(state);
  const cv::Point2d ring = panels[0].toView(blobs_[0][0]) + cv::Point2d(8.0, 0.0);
  EXPECT_TRUE(colourNear(composeView(state, &rig_, {}, 0), ring, kChainColour, 1));
  EXPECT_FALSE(colourNear(composeView(state, nullptr, {}, 0), ring, kChainColour, 1));
  pose_t lost = poseOf(glove_, chain_, 7);
  lost.tracking_state = pose_t::LOST;
  state.addPose(lost, 0, 0);
  EXPECT_FALSE(colourNear(composeView(state, &rig_, {}, 0), ring, kChainColour, 1));
  // Blobs are drawn either way.
  EXPECT_EQ(at(composeView(state, nullptr, {1, -1}, 0), panels[0].toView(blobs_[0][0])), colourOf(kBlobColour));
}

TEST(ViewerState, ImageSetsPairByCameraAndSequence) {
  const Rig rig = sim::makeRig();
  ViewerState state;
  EXPECT_FALSE(state.completeImageSequence());
  state.addDebugImage(debugImage(rig, 0, 10, 4, {}));
  state.addDebugImage(debugImage(rig, 1, 10, 4, {}));
  state.addDebugImage(debugImage(rig, 0, 11, 4, {}));  // camera 1's image of 11 is still on its way
  EXPECT_EQ(state.completeImageSequence(), 10);
  EXPECT_EQ(state.completeImageSets(), 1);
  state.addDebugImage(debugImage(rig, 1, 11, 4, {Vec2(5.0, 6.0)}));
  EXPECT_EQ(state.completeImageSequence(), 11);
  EXPECT_EQ(state.completeImageSets(), 2);
  EXPECT_EQ(state.blobCentroids(11, 1), std::vector<Vec2>{Vec2(5.0, 6.0)});

  // Recorded blobs of the same frame set take precedence (full double centroids).
  blobs_t recorded{};
  recorded.sequence = 11;
  recorded.camera_count = 2;
  recorded.cameras.resize(2);
  recorded.cameras[1].blob_count = 1;
  recorded.cameras[1].blobs.resize(1);
  recorded.cameras[1].blobs[0].centroid_u_px = 5.125;
  recorded.cameras[1].blobs[0].centroid_v_px = 6.25;
  state.addBlobs(recorded);
  EXPECT_EQ(state.blobCentroids(11, 1), std::vector<Vec2>{Vec2(5.125, 6.25)});

  // The pose of the displayed set, not merely the newest.
  pose_t pose{};
  pose.sequence = 11;
  state.addPose(pose, 1'000'000'000, 0);
  pose.sequence = 12;
  state.addPose(pose, 1'100'000'000, 0);
  EXPECT_EQ(state.pose(11)->sequence, 11);
  EXPECT_EQ(state.pose(99)->sequence, 12);
  EXPECT_EQ(state.poseRateHz(1'500'000'000), 2.0);
  EXPECT_EQ(state.poseRateHz(2'050'000'000), 1.0);
}

}  // namespace
}  // namespace fingertrack::viewer
