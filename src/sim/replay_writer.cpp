#include "fingertrack/sim/replay_writer.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack::sim {

std::string cameraDirectoryName(CameraIndex camera) {
  static const char* names[] = {"left", "right"};
  return camera < 2 ? std::string(names[camera]) : "camera" + std::to_string(camera);
}

namespace {

std::ofstream openOrThrow(const std::filesystem::path& path) {
  std::ofstream out(path);
  if (!out) throw InputError(path.string(), "", "", "cannot be opened for writing");
  return out;
}

}  // namespace

std::string truthCsvHeader(int camera_count) {
  std::string h = "index,t_ns";
  for (int m = 0; m < kMarkerCount; ++m)
    for (const char* axis : {"x", "y", "z"}) h += ",p" + std::to_string(m) + "_" + axis;
  h += ",alpha,beta,tip_x,tip_y,tip_z,tip_qw,tip_qx,tip_qy,tip_qz,grab";
  for (int c = 0; c < camera_count; ++c)
    for (int m = 0; m < kMarkerCount; ++m)
      h += ",vis_c" + std::to_string(c) + "_p" + std::to_string(m);
  for (int c = 0; c < camera_count; ++c)
    for (int m = 0; m < kMarkerCount; ++m)
      for (const char* axis : {"u", "v"})
        h += ",px_c" + std::to_string(c) + "_p" + std::to_string(m) + "_" + axis;
  for (int c = 0; c < camera_count; ++c)
    for (int m = 0; m < kMarkerCount; ++m)
      h += ",occ_c" + std::to_string(c) + "_p" + std::to_string(m);
  return h;
}

std::string truthCsvLine(const FrameTruth& t) {
  std::string line = std::to_string(t.index) + "," + std::to_string(t.t_ns);
  char buf[64];
  auto add = [&](double v, const char* format) {
    std::snprintf(buf, sizeof(buf), format, v);
    line += ',';
    line += buf;
  };
  for (const Vec3& p : t.markers)
    for (int k = 0; k < 3; ++k) add(p[k], "%.9f");
  add(t.pose.alpha, "%.9f");
  add(t.pose.beta, "%.9f");
  const Vec3 tip = t.T_world_tip.translation();
  for (int k = 0; k < 3; ++k) add(tip[k], "%.9f");
  const Quat q(t.T_world_tip.rotation());
  for (double v : {q.w(), q.x(), q.y(), q.z()}) add(v, "%.9f");
  line += t.grab ? ",1" : ",0";
  for (const auto& camera : t.visible)
    for (bool v : camera) line += v ? ",1" : ",0";
  for (const auto& camera : t.projected_px)
    for (const Vec2& p : camera) {
      add(p.x(), "%.4f");
      add(p.y(), "%.4f");
    }
  for (const auto& camera : t.occluded)
    for (bool v : camera) line += v ? ",1" : ",0";
  return line;
}

void writeReplay(const std::string& dir, Simulator& simulator, int first, int count) {
  if (first < 0 || first >= simulator.frameCount())
    throw InputError(dir, "first", std::to_string(first),
                     "must be in [0, " + std::to_string(simulator.frameCount()) + ")");
  if (count < 1 || first + count > simulator.frameCount())
    throw InputError(dir, "count", std::to_string(count),
                     "must be >= 1 with first + count <= " +
                         std::to_string(simulator.frameCount()));
  namespace fs = std::filesystem;
  const fs::path root(dir);
  const int cameras = simulator.rig().cameraCount();
  std::error_code ec;
  for (CameraIndex c = 0; c < cameras; ++c) {
    fs::create_directories(root / cameraDirectoryName(c), ec);
    if (ec) throw InputError(dir, "", (root / cameraDirectoryName(c)).string(),
                             "cannot create directory: " + ec.message());
  }
  saveStereoCalibration((root / "calibration.yaml").string(), simulator.rig());
  saveGlove((root / "glove.yaml").string(), simulator.glove());

  std::ofstream frames = openOrThrow(root / "frames.csv");
  std::ofstream truth_csv = openOrThrow(root / "truth.csv");
  frames << "index,t_ns\n";
  truth_csv << truthCsvHeader(cameras) << '\n';
  const std::vector<int> png_params{cv::IMWRITE_PNG_COMPRESSION, 1};
  std::vector<Image> images;
  FrameTruth truth;
  char name[32];
  for (int i = first; i < first + count; ++i) {
    simulator.render(i, images, truth);
    std::snprintf(name, sizeof(name), "%06d.png", i);
    for (CameraIndex c = 0; c < cameras; ++c) {
      Image& image = images[static_cast<size_t>(c)];
      const cv::Mat mat(image.height_px, image.width_px, CV_8UC1, image.pixels.data());
      const fs::path path = root / cameraDirectoryName(c) / name;
      if (!cv::imwrite(path.string(), mat, png_params))
        throw InputError(path.string(), "", "", "cannot be written");
    }
    frames << i << ',' << truth.t_ns << '\n';
    truth_csv << truthCsvLine(truth) << '\n';
  }
  if (!frames || !truth_csv) throw InputError(dir, "", "", "frames.csv or truth.csv could not be written");
}

}  // namespace fingertrack::sim
