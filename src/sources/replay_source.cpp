#include "fingertrack/sources/replay_source.hpp"

#include <charconv>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sim/replay_writer.hpp"

namespace fingertrack {
namespace {

bool parseInt64(std::string_view text, std::int64_t& out) {
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
  return ec == std::errc() && end == text.data() + text.size();
}

std::string pngName(std::int64_t index) {
  char name[32];
  std::snprintf(name, sizeof name, "%06lld.png", static_cast<long long>(index));
  return name;
}

}  // namespace

Violations ReplaySourceOptions::validate() const {
  Checks checks;
  checks.inRange("rate", rate, 0.0, 1000.0);
  checks.inRange("camera_count", camera_count, 2, 16);
  return checks.take();
}

ReplaySource::ReplaySource(std::string directory, ReplaySourceOptions options)
    : FrameSetSource("replay", options.camera_count, options.rate),
      directory_(std::move(directory)) {
  throwIfInvalid("--source replay:" + directory_, options.validate(), "replay.");
  namespace fs = std::filesystem;
  const fs::path root(directory_);
  const std::string csv = (root / "frames.csv").string();
  std::ifstream in(csv);
  if (!in) throw InputError(csv, "", "", "cannot be read (a replay directory holds frames.csv)");
  std::string line;
  if (!std::getline(in, line) || line != "index,t_ns")
    throw InputError(csv, "line 1", line, "must be the header 'index,t_ns'");
  for (int number = 2; std::getline(in, line); ++number) {
    if (line.empty()) continue;
    const auto comma = line.find(',');
    Entry entry{};
    if (comma == std::string::npos ||
        !parseInt64(std::string_view(line).substr(0, comma), entry.index) ||
        !parseInt64(std::string_view(line).substr(comma + 1), entry.t_ns))
      throw InputError(csv, "line " + std::to_string(number), line,
                       "must be 'index,t_ns' with two integers");
    if (!entries_.empty() && entry.t_ns <= entries_.back().t_ns)
      throw InputError(csv, "line " + std::to_string(number), line,
                       "t_ns must increase from line to line");
    entries_.push_back(entry);
  }
  if (entries_.empty()) throw InputError(csv, "", "", "lists no frames");
  for (const Entry& entry : entries_)
    for (CameraIndex c = 0; c < options.camera_count; ++c) {
      const fs::path png = root / sim::cameraDirectoryName(c) / pngName(entry.index);
      if (!fs::exists(png))
        throw InputError(csv, "index", std::to_string(entry.index),
                         "has no image " + png.string());
    }
  images_.resize(static_cast<std::size_t>(options.camera_count));
}

bool ReplaySource::loadNextSet(std::vector<const Image*>& images, SetInfo& info) noexcept {
  if (next_ >= entries_.size()) return false;
  const Entry& entry = entries_[next_++];
  info.sequence = entry.index;
  info.t_ns = entry.t_ns;
  try {
    for (std::size_t c = 0; c < images_.size(); ++c) {
      // PNG decoding allocates inside OpenCV; replay is an offline source, the live path never
      // decodes files.
      const cv::Mat decoded =
          cv::imread(directory_ + "/" + sim::cameraDirectoryName(static_cast<CameraIndex>(c)) +
                         "/" + pngName(entry.index),
                     cv::IMREAD_GRAYSCALE);
      if (decoded.empty() || decoded.type() != CV_8UC1 || !decoded.isContinuous()) return false;
      Image& image = images_[c];
      image.width_px = decoded.cols;
      image.height_px = decoded.rows;
      image.pixels.resize(decoded.total());
      std::memcpy(image.pixels.data(), decoded.data, decoded.total());
      images[c] = &image;
    }
  } catch (...) {
    return false;
  }
  return true;
}

}  // namespace fingertrack
