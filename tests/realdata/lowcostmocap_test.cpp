// Real images nobody on the project made: 20 frames × 3 cameras of one IR marker
// (tests/data/lowcostmocap_ir_3cam_singlemarker, labels made by hand, see LABELS.md there).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <span>
#include <vector>
#include <opencv2/imgcodecs.hpp>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/stereo/epipolar.hpp"
#include "fingertrack/vision/segmentation.hpp"
#include "lowcostmocap_reference.hpp"

namespace fingertrack::realdata {
namespace {

constexpr int kFrames = 20;
constexpr int kCameras = 3;

/// The data set's own recipe: threshold 200 puts the green overlay (≈150 grey) below threshold;
/// the default shape limits reject what of it might pass.
SegmentOptions realOptions() {
  SegmentOptions options;
  options.threshold = 200;
  return options;
}

ImageView viewOf(const cv::Mat& grey) {
  return {grey.ptr<std::uint8_t>(0), grey.cols, grey.rows, static_cast<std::ptrdiff_t>(grey.step)};
}

struct Detections {
  std::map<std::pair<int, int>, std::vector<Blob>> blobs;  // (camera, frame) → blobs
};

const Detections& detections() {
  static const Detections all = [] {
    Detections d;
    SegmentScratch scratch;
    for (int camera = 0; camera < kCameras; ++camera) {
      for (int frame = 0; frame < kFrames; ++frame) {
        const cv::Mat grey =
            cv::imread(imagePath(lowCostMocapDir(), camera, frame), cv::IMREAD_GRAYSCALE);
        if (grey.empty() || grey.cols != 640 || grey.rows != 480) {
          ADD_FAILURE() << "cannot read " << imagePath(lowCostMocapDir(), camera, frame);
          continue;
        }
        segment(viewOf(grey), realOptions(), scratch, d.blobs[{camera, frame}]);
      }
    }
    return d;
  }();
  return all;
}

const std::vector<FrameLabel>& labels() {
  static const std::vector<FrameLabel> all =
      loadLabels(lowCostMocapDir() + "/labels.csv");
  return all;
}

TEST(LowCostMocap, LabelsCoverEveryImageOnce) {
  std::map<std::pair<int, int>, int> count;
  for (const FrameLabel& label : labels()) ++count[{label.camera, label.frame}];
  EXPECT_EQ(count.size(), static_cast<size_t>(kFrames * kCameras));
  for (const auto& [key, n] : count) EXPECT_EQ(n, 1) << "camera " << key.first << " frame " << key.second;
}

TEST(LowCostMocap, CalibrationFileIsTheReferenceCalibration) {
  const Rig loaded = loadStereoCalibration(lowCostMocapDir() + "/calibration_cam01.yaml");
  const Rig reference = referenceRig(lowCostMocapDir(), 0, 1);
  ASSERT_EQ(loaded.cameraCount(), 2);
  for (CameraIndex i = 0; i < 2; ++i) {
    const CameraIntrinsics& a = loaded.camera(i).model.intrinsics();
    const CameraIntrinsics& b = reference.camera(i).model.intrinsics();
    EXPECT_EQ(a.width_px, 640);
    EXPECT_EQ(a.height_px, 480);
    EXPECT_LT((a.K() - b.K()).cwiseAbs().maxCoeff(), 1e-9);
    for (size_t k = 0; k < 5; ++k) EXPECT_NEAR(a.distortion[k], b.distortion[k], 1e-12);
    EXPECT_LT((loaded.camera(i).T_world_cam.matrix() - reference.camera(i).T_world_cam.matrix())
                  .cwiseAbs()
                  .maxCoeff(),
              1e-9);
  }
  // The README's scale: the cameras are about 0.8 m apart.
  EXPECT_NEAR(loaded.relativePose(0, 1).translation().norm(), 0.826, 0.01);
}

TEST(LowCostMocap, SegmentationFindsTheHandLabelledMarker) {
  double sum_error = 0, max_error = 0;
  int checked = 0;
  for (const FrameLabel& label : labels()) {
    SCOPED_TRACE(testing::Message() << "camera " << label.camera << " frame " << label.frame);
    const std::vector<Blob>& blobs = detections().blobs.at({label.camera, label.frame});
    switch (label.visibility) {
      case Visibility::kFull: {
        ASSERT_EQ(blobs.size(), 1u);
        const double error = (blobs[0].centroid_px - label.pixel).norm();
        EXPECT_LE(error, 1.0) << "blob at " << blobs[0].centroid_px.transpose() << ", label "
                              << label.pixel.transpose();
        sum_error += error;
        max_error = std::max(max_error, error);
        ++checked;
        break;
      }
      case Visibility::kNone:
        EXPECT_TRUE(blobs.empty());
        break;
      case Visibility::kCut:
        // Only a sliver at the border is in the image; whatever is found must be that sliver.
        for (const Blob& blob : blobs) {
          EXPECT_LE((blob.centroid_px - label.pixel).norm(), 5.0);
          EXPECT_TRUE(blob.max_y >= 477 || blob.min_y <= 2 || blob.min_x <= 2 || blob.max_x >= 637);
        }
        break;
    }
  }
  ASSERT_GT(checked, 0);
  std::printf("segmentation vs hand labels: %d markers, mean %.3f px, max %.3f px\n", checked,
              sum_error / checked, max_error);
}

TEST(LowCostMocap, TriangulatedMarkerReprojectsAsWellAsTheReferenceTooling) {
  const Rig rig = loadStereoCalibration(lowCostMocapDir() + "/calibration_cam01.yaml");
  std::map<std::pair<int, int>, const FrameLabel*> by_image;
  for (const FrameLabel& label : labels()) by_image[{label.camera, label.frame}] = &label;

  double sum_reprojection = 0, max_reprojection = 0, min_depth = 1e9, max_depth = 0;
  int points = 0, observations = 0;
  std::vector<ImagePoint> undistorted;
  for (int frame = 0; frame < kFrames; ++frame) {
    if (by_image.at({0, frame})->visibility != Visibility::kFull ||
        by_image.at({1, frame})->visibility != Visibility::kFull) {
      continue;
    }
    const std::vector<Blob>& blobs0 = detections().blobs.at({0, frame});
    const std::vector<Blob>& blobs1 = detections().blobs.at({1, frame});
    if (blobs0.size() != 1 || blobs1.size() != 1) {
      ADD_FAILURE() << "frame " << frame << ": expected one blob per camera";
      continue;
    }
    const Vec2 pixels[2] = {blobs0[0].centroid_px, blobs1[0].centroid_px};
    TriangulationInput inputs[2];
    for (CameraIndex camera = 0; camera < 2; ++camera) {
      undistortPoints(rig.camera(camera).model, std::span(&pixels[camera], 1), undistorted);
      inputs[camera] = {camera, undistorted[0]};
    }
    const std::optional<Vec3> triangulated = triangulate(rig, inputs);
    ASSERT_TRUE(triangulated.has_value()) << "frame " << frame;
    const Vec3 p_world = *triangulated;
    const double depth = (rig.camera(0).T_world_cam.inverse() * p_world).z();
    min_depth = std::min(min_depth, depth);
    max_depth = std::max(max_depth, depth);
    ++points;
    for (CameraIndex camera = 0; camera < 2; ++camera) {
      const std::optional<Vec2> projected = rig.project(camera, p_world);
      ASSERT_TRUE(projected.has_value()) << "frame " << frame;
      const double error = (*projected - pixels[camera]).norm();
      sum_reprojection += error;
      max_reprojection = std::max(max_reprojection, error);
      ++observations;
    }
  }
  ASSERT_GE(points, 19) << "every frame has the marker in cameras 0 and 1";
  const double mean = sum_reprojection / observations;
  std::printf("cameras 0+1: %d points, reprojection mean %.3f px, max %.3f px, depth %.2f–%.2f m\n",
              points, mean, max_reprojection, min_depth, max_depth);
  EXPECT_LE(mean, 1.7) << "the reference tooling reached 1.7 px with three cameras";
  // The README's depths from camera 0 over all three cameras: 0.8–1.65 m.
  EXPECT_GT(min_depth, 0.6);
  EXPECT_LT(max_depth, 2.0);
}

}  // namespace
}  // namespace fingertrack::realdata
