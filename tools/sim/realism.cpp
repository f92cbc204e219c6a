#include "realism.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <numeric>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/simulator.hpp"

namespace fingertrack::sim {
namespace {

/// Same threshold as the data README: it ignores the overlay text (grey ~150).
constexpr int kBlobThreshold = 200;
constexpr double kProfileBinRel = 0.25;
constexpr int kProfileBins = 16;  // up to 4 R
constexpr double kFineBinPx = 0.5;

struct Frame {
  cv::Mat grey;   // CV_8U
  cv::Mat valid;  // CV_8U, 0 where an overlay drawn by the recording software covers the image
};

struct BlobStats {
  double radius_half_px = 0.0;
  double peak = 0.0;
  double plateau_mean = 0.0;
  double plateau_sigma = 0.0;
  double saturated_fraction = 0.0;
  double edge_10_90_px = 0.0;
  std::array<double, 3> halo{};  // above background at 1.5 R, 2 R, 3 R
  double halo_extent_rel = 0.0;
  std::vector<double> profile_rel;  // mean grey in r/R bins
};

struct BackgroundStats {
  std::vector<int> histogram = std::vector<int>(256, 0);
  double residual_sum_sq = 0.0;
  long residual_count = 0;
};

Frame loadRealFrame(const std::string& path) {
  const cv::Mat colour = cv::imread(path, cv::IMREAD_COLOR);
  if (colour.empty()) throw InputError(path, "", "", "is not a readable image");
  Frame f;
  cv::cvtColor(colour, f.grey, cv::COLOR_BGR2GRAY);
  cv::Mat overlay(colour.size(), CV_8U);
  for (int y = 0; y < colour.rows; ++y)
    for (int x = 0; x < colour.cols; ++x) {
      const cv::Vec3b p = colour.at<cv::Vec3b>(y, x);
      // The overlay is green; JPEG chroma subsampling smears it by a pixel.
      overlay.at<std::uint8_t>(y, x) = p[1] - std::max(p[0], p[2]) > 8 ? 255 : 0;
    }
  cv::dilate(overlay, overlay, cv::Mat::ones(3, 3, CV_8U));
  f.valid = 255 - overlay;
  return f;
}

/// Radial mean of valid pixels around `centre` in bins of `bin` pixels up to `max_r`.
std::vector<double> radialProfile(const Frame& f, const Vec2& centre, double bin, double max_r) {
  const int n = static_cast<int>(std::ceil(max_r / bin));
  std::vector<double> sum(static_cast<size_t>(n), 0.0), count(static_cast<size_t>(n), 0.0);
  const int x0 = std::max(0, static_cast<int>(centre.x() - max_r));
  const int x1 = std::min(f.grey.cols - 1, static_cast<int>(centre.x() + max_r) + 1);
  const int y0 = std::max(0, static_cast<int>(centre.y() - max_r));
  const int y1 = std::min(f.grey.rows - 1, static_cast<int>(centre.y() + max_r) + 1);
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      if (!f.valid.at<std::uint8_t>(y, x)) continue;
      const double r = std::hypot(x - centre.x(), y - centre.y());
      const int b = static_cast<int>(r / bin);
      if (b >= n) continue;
      sum[static_cast<size_t>(b)] += f.grey.at<std::uint8_t>(y, x);
      count[static_cast<size_t>(b)] += 1.0;
    }
  std::vector<double> mean(static_cast<size_t>(n), std::nan(""));
  for (size_t i = 0; i < mean.size(); ++i)
    if (count[i] > 0) mean[i] = sum[i] / count[i];
  return mean;
}

/// First radius (bin centres, linear interpolation) where the profile drops below `level`.
double crossing(const std::vector<double>& profile, double bin, double level) {
  double prev_r = -1.0, prev_v = 0.0;
  for (size_t i = 0; i < profile.size(); ++i) {
    if (std::isnan(profile[i])) continue;
    const double r = (static_cast<double>(i) + 0.5) * bin;
    if (profile[i] < level) {
      if (prev_r < 0.0) return r;
      return prev_r + (prev_v - level) / (prev_v - profile[i]) * (r - prev_r);
    }
    prev_r = r;
    prev_v = profile[i];
  }
  return std::nan("");
}

double percentileOf(const std::vector<int>& histogram, double q) {
  const long total = std::accumulate(histogram.begin(), histogram.end(), 0L);
  long acc = 0;
  for (size_t v = 0; v < histogram.size(); ++v) {
    acc += histogram[v];
    if (static_cast<double>(acc) >= q * static_cast<double>(total)) return static_cast<double>(v);
  }
  return 255.0;
}

double median(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return std::isnan(x); }), v.end());
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

/// Blob centres: (I − threshold)-weighted centroids of the components above the threshold.
/// Components are found after a small dilation so that an overlay cross does not split a blob.
std::vector<Vec2> blobCentres(const Frame& f, int min_area) {
  cv::Mat bright = (f.grey > kBlobThreshold) & f.valid;
  cv::Mat joined;
  cv::dilate(bright, joined, cv::Mat::ones(5, 5, CV_8U));
  cv::Mat labels;
  const int n = cv::connectedComponents(joined, labels, 8, CV_32S);
  std::vector<double> w(static_cast<size_t>(n), 0.0), wx(w), wy(w);
  std::vector<int> area(static_cast<size_t>(n), 0);
  for (int y = 0; y < f.grey.rows; ++y)
    for (int x = 0; x < f.grey.cols; ++x) {
      if (!bright.at<std::uint8_t>(y, x)) continue;
      const auto l = static_cast<size_t>(labels.at<int>(y, x));
      const double weight = f.grey.at<std::uint8_t>(y, x) - kBlobThreshold;
      w[l] += weight;
      wx[l] += weight * x;
      wy[l] += weight * y;
      ++area[l];
    }
  std::vector<Vec2> centres;
  for (size_t l = 1; l < w.size(); ++l)
    if (area[l] >= min_area && w[l] > 0) centres.emplace_back(wx[l] / w[l], wy[l] / w[l]);
  return centres;
}

BlobStats measureBlob(const Frame& f, const Vec2& centre, double background) {
  BlobStats s;
  const std::vector<double> fine = radialProfile(f, centre, kFineBinPx, 40.0);
  s.radius_half_px = crossing(fine, kFineBinPx, 0.5 * (255.0 + background));
  if (std::isnan(s.radius_half_px)) return s;
  const double R = s.radius_half_px;
  s.profile_rel = radialProfile(f, centre, kProfileBinRel * R, kProfileBins * kProfileBinRel * R);

  std::vector<double> plateau;
  int saturated = 0, inside = 0;
  for (int y = static_cast<int>(centre.y() - R) - 1; y <= static_cast<int>(centre.y() + R) + 1; ++y)
    for (int x = static_cast<int>(centre.x() - R) - 1; x <= static_cast<int>(centre.x() + R) + 1; ++x) {
      if (x < 0 || y < 0 || x >= f.grey.cols || y >= f.grey.rows) continue;
      if (!f.valid.at<std::uint8_t>(y, x)) continue;
      const double r = std::hypot(x - centre.x(), y - centre.y());
      const int v = f.grey.at<std::uint8_t>(y, x);
      if (r < R) {
        ++inside;
        saturated += v >= 254 ? 1 : 0;
        s.peak = std::max(s.peak, static_cast<double>(v));
      }
      if (r < R - 1.5) plateau.push_back(v);
    }
  s.saturated_fraction = inside > 0 ? static_cast<double>(saturated) / inside : std::nan("");
  if (plateau.size() >= 3) {
    const double mean = std::accumulate(plateau.begin(), plateau.end(), 0.0) / static_cast<double>(plateau.size());
    double ss = 0.0;
    for (double v : plateau) ss += (v - mean) * (v - mean);
    s.plateau_mean = mean;
    s.plateau_sigma = std::sqrt(ss / static_cast<double>(plateau.size() - 1));
  } else {
    s.plateau_mean = s.plateau_sigma = std::nan("");
  }
  const double top = std::isnan(s.plateau_mean) ? 250.0 : s.plateau_mean;
  const double r90 = crossing(fine, kFineBinPx, background + 0.9 * (top - background));
  const double r10 = crossing(fine, kFineBinPx, background + 0.1 * (top - background));
  s.edge_10_90_px = r10 - r90;
  const double at[3] = {1.5, 2.0, 3.0};
  for (int k = 0; k < 3; ++k) {
    const auto bin = static_cast<size_t>(at[k] * R / kFineBinPx);
    s.halo[static_cast<size_t>(k)] = bin < fine.size() ? fine[bin] - background : std::nan("");
  }
  s.halo_extent_rel = std::nan("");
  for (size_t i = static_cast<size_t>(R / kFineBinPx); i < fine.size(); ++i)
    if (!std::isnan(fine[i]) && fine[i] - background < 2.0) {
      s.halo_extent_rel = (static_cast<double>(i) + 0.5) * kFineBinPx / R;
      break;
    }
  return s;
}

void accumulateBackground(const Frame& f, const std::vector<Vec2>& centres, double exclusion_px,
                          BackgroundStats& bg) {
  cv::Mat mean_f;
  cv::Mat grey_f;
  f.grey.convertTo(grey_f, CV_64F);
  cv::blur(grey_f, mean_f, cv::Size(3, 3), cv::Point(-1, -1), cv::BORDER_REPLICATE);
  cv::Mat valid3;
  cv::erode(f.valid, valid3, cv::Mat::ones(3, 3, CV_8U));
  for (int y = 1; y < f.grey.rows - 1; ++y)
    for (int x = 1; x < f.grey.cols - 1; ++x) {
      if (!valid3.at<std::uint8_t>(y, x)) continue;
      bool near = false;
      for (const Vec2& c : centres) near = near || std::hypot(x - c.x(), y - c.y()) < exclusion_px;
      if (near) continue;
      ++bg.histogram[f.grey.at<std::uint8_t>(y, x)];
      const double m = mean_f.at<double>(y, x);
      // Noise is measured where the signal is above the black clamp and below any blob.
      if (m >= 4.0 && m <= 60.0) {
        const double r = grey_f.at<double>(y, x) - m;
        bg.residual_sum_sq += r * r;
        ++bg.residual_count;
      }
    }
}

struct Summary {
  std::string label;
  BackgroundStats background;
  std::vector<BlobStats> blobs;
  int frames = 0;
};

void measureFrame(const Frame& f, int min_area, Summary& summary) {
  const std::vector<Vec2> centres = blobCentres(f, min_area);
  ++summary.frames;
  accumulateBackground(f, centres, 40.0, summary.background);
  for (const Vec2& c : centres) {
    bool isolated = true;
    for (const Vec2& o : centres) isolated = isolated && (o == c || (o - c).norm() > 40.0);
    if (isolated) summary.blobs.push_back(measureBlob(f, c, 0.0));
  }
}

std::string fmt(double v, int decimals = 1) {
  if (std::isnan(v)) return "–";
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  return buf;
}

template <class Get>
std::string blobMedian(const Summary& s, Get get, int decimals = 1) {
  std::vector<double> v;
  for (const BlobStats& b : s.blobs) v.push_back(get(b));
  return fmt(median(v), decimals);
}

void backgroundRow(std::ostream& out, const std::string& name, const std::vector<Summary>& all,
                   double (*get)(const BackgroundStats&), int decimals) {
  out << "| " << name;
  for (const Summary& s : all) out << " | " << fmt(get(s.background), decimals);
  out << " |\n";
}

void tableHeader(std::ostream& out, const std::string& first_column, const std::vector<Summary>& all) {
  out << "| " << first_column;
  for (const Summary& s : all) out << " | " << s.label;
  out << " |\n|---";
  for (size_t i = 0; i < all.size(); ++i) out << "|---";
  out << "|\n";
}

}  // namespace

void writeRealismReport(const RealismOptions& options, std::ostream& out) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(options.real_dir))
    throw InputError("realism", "--real-dir", options.real_dir, "must be a directory");
  if (options.sim_frames < 1)
    throw InputError("realism", "--frames", std::to_string(options.sim_frames), "must be >= 1");

  Summary dark{"real, frames 0–9 (dark room)", {}, {}, 0};
  Summary lit{"real, frames 10–19 (person visible)", {}, {}, 0};
  for (int camera = 0; camera < 16; ++camera) {
    const fs::path dir = fs::path(options.real_dir) / ("camera_" + std::to_string(camera));
    if (!fs::is_directory(dir)) continue;
    for (int i = 0; i < 20; ++i) {
      const fs::path path = dir / ("image_" + std::to_string(i) + ".jpg");
      if (!fs::exists(path)) continue;
      measureFrame(loadRealFrame(path.string()), 8, i < 10 ? dark : lit);
    }
  }
  if (dark.frames + lit.frames == 0)
    throw InputError("realism", "--real-dir", options.real_dir,
                     "must contain camera_N/image_M.jpg frames");
  std::vector<double> real_radii;
  for (const Summary* s : {&dark, &lit})
    for (const BlobStats& b : s->blobs) real_radii.push_back(b.radius_half_px);
  const double real_radius = median(real_radii);

  // Simulated frames: the still scenario without clutter, the ball sized so that its image
  // radius matches the real blobs' median half-maximum radius in camera 0.
  const Rig rig = makeRig();
  ScenarioSpec spec = scenarioByName("static");
  spec.frames = options.sim_frames;
  GloveModel glove;
  const Vec3 p0 = markerPositions(glove, sampleMotion(spec, 0.0).pose)[0];
  const double distance = (rig.camera(0).T_world_cam.inverse() * p0).z();
  glove.ball_diameter = std::clamp(2.0 * real_radius * distance / rig.camera(0).model.intrinsics().fx_px,
                                   0.002, 0.015);
  Simulator simulator(rig, glove, spec);
  Summary sim{"simulated (defaults, matched blob size)", {}, {}, 0};
  std::vector<Image> images;
  FrameTruth truth;
  for (int i = 0; i < options.sim_frames; ++i) {
    simulator.render(i, images, truth);
    for (const Image& image : images) {
      Frame f;
      f.grey = cv::Mat(image.height_px, image.width_px, CV_8U,
                       const_cast<std::uint8_t*>(image.pixels.data())).clone();
      f.valid = cv::Mat(f.grey.size(), CV_8U, cv::Scalar(255));
      measureFrame(f, 8, sim);
    }
  }

  const std::vector<Summary> all{dark, lit, sim};
  out << "### Background (pixels more than 40 px from any blob, overlay masked)\n\n";
  tableHeader(out, "statistic", all);
  out << "| images measured";
  for (const Summary& s : all) out << " | " << s.frames;
  out << " |\n";
  backgroundRow(out, "median (p50)", all, [](const BackgroundStats& b) { return percentileOf(b.histogram, 0.5); }, 0);
  backgroundRow(out, "p90", all, [](const BackgroundStats& b) { return percentileOf(b.histogram, 0.9); }, 0);
  backgroundRow(out, "p99", all, [](const BackgroundStats& b) { return percentileOf(b.histogram, 0.99); }, 0);
  backgroundRow(out, "p99.9", all, [](const BackgroundStats& b) { return percentileOf(b.histogram, 0.999); }, 0);
  backgroundRow(out, "max", all, [](const BackgroundStats& b) { return percentileOf(b.histogram, 1.0); }, 0);
  backgroundRow(out, "fraction at 0", all, [](const BackgroundStats& b) {
    const long total = std::accumulate(b.histogram.begin(), b.histogram.end(), 0L);
    return static_cast<double>(b.histogram[0]) / static_cast<double>(total);
  }, 3);
  backgroundRow(out, "mean", all, [](const BackgroundStats& b) {
    double s = 0.0;
    long n = 0;
    for (size_t v = 0; v < b.histogram.size(); ++v) {
      s += static_cast<double>(v) * b.histogram[v];
      n += b.histogram[v];
    }
    return s / static_cast<double>(n);
  }, 2);
  backgroundRow(out, "noise sigma (3×3 residual, local mean 4–60)", all, [](const BackgroundStats& b) {
    return b.residual_count > 0 ? std::sqrt(b.residual_sum_sq / static_cast<double>(b.residual_count) * 9.0 / 8.0)
                                : std::nan("");
  }, 2);
  backgroundRow(out, "share of pixels with local mean 4–60", all, [](const BackgroundStats& b) {
    const long total = std::accumulate(b.histogram.begin(), b.histogram.end(), 0L);
    return static_cast<double>(b.residual_count) / static_cast<double>(total);
  }, 3);

  out << "\n### Blob (medians over isolated blobs; R = radius where the profile crosses half of 255)\n\n";
  tableHeader(out, "statistic", all);
  auto blobRow = [&](const std::string& name, auto get, int decimals) {
    out << "| " << name;
    for (const Summary& s : all) out << " | " << blobMedian(s, get, decimals);
    out << " |\n";
  };
  out << "| blobs measured";
  for (const Summary& s : all) out << " | " << s.blobs.size();
  out << " |\n";
  blobRow("R (px)", [](const BlobStats& b) { return b.radius_half_px; }, 2);
  blobRow("peak", [](const BlobStats& b) { return b.peak; }, 0);
  blobRow("plateau mean (r < R − 1.5)", [](const BlobStats& b) { return b.plateau_mean; }, 1);
  blobRow("plateau sigma", [](const BlobStats& b) { return b.plateau_sigma; }, 2);
  blobRow("saturated (≥ 254) fraction of r < R", [](const BlobStats& b) { return b.saturated_fraction; }, 3);
  blobRow("edge width 90 % → 10 % (px)", [](const BlobStats& b) { return b.edge_10_90_px; }, 2);
  blobRow("halo at 1.5 R (DN)", [](const BlobStats& b) { return b.halo[0]; }, 1);
  blobRow("halo at 2 R (DN)", [](const BlobStats& b) { return b.halo[1]; }, 1);
  blobRow("halo at 3 R (DN)", [](const BlobStats& b) { return b.halo[2]; }, 1);
  blobRow("halo extent: first r/R with profile < 2 DN", [](const BlobStats& b) { return b.halo_extent_rel; }, 2);

  out << "\n### Radial profile (per r/R bin: median over blobs of the mean grey in the bin)\n\n";
  tableHeader(out, "r/R", all);
  for (int bin = 0; bin < kProfileBins; ++bin) {
    out << "| " << fmt(bin * kProfileBinRel, 2) << "–" << fmt((bin + 1) * kProfileBinRel, 2);
    for (const Summary& s : all) {
      std::vector<double> v;
      for (const BlobStats& b : s.blobs)
        if (static_cast<size_t>(bin) < b.profile_rel.size()) v.push_back(b.profile_rel[static_cast<size_t>(bin)]);
      out << " | " << fmt(median(v), 0);
    }
    out << " |\n";
  }
  out << "\nSimulated: " << sim.frames << " images of the `static` scenario at "
      << rig.camera(0).model.width() << "×" << rig.camera(0).model.height()
      << ", ball diameter " << fmt(glove.ball_diameter * 1000.0, 2) << " mm (matched to the real median R = "
      << fmt(real_radius, 2) << " px).\n";
}

}  // namespace fingertrack::sim
