#include "blobs_log.hpp"

#include <filesystem>
#include <string_view>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/publish/recorded_blobs.hpp"

namespace fingertrack::calibration {

BlobsLogWriter::BlobsLogWriter(const std::string& path, const std::string& option) {
  const std::filesystem::path parent = std::filesystem::absolute(path).parent_path();
  if (!std::filesystem::is_directory(parent))
    throw InputError("command line", option, path, "its directory " + parent.string() + " does not exist");
  LcmPublisherOptions options;
  options.url = "file://" + path + "?mode=w";
  options.threaded = false;
  publisher_ = std::make_unique<LcmPublisher>(options);
}

BlobsLogWriter::~BlobsLogWriter() { publisher_->flush(); }

void BlobsLogWriter::write(const FrameMetadata& frame, std::span<const std::vector<Blob>> blobs,
                           std::span<const std::int64_t> sequences) {
  toBlobs(frame, blobs, sequences, message_);
  publisher_->publish(kBlobsChannel, message_);
}

void BlobsLogWriter::write(const BlobFrame& frame, std::int64_t sequence) {
  blobs_.resize(frame.blobs.size());
  for (std::size_t c = 0; c < frame.blobs.size(); ++c) {
    blobs_[c].clear();
    for (const Vec2& centroid : frame.blobs[c]) {
      Blob blob;
      blob.centroid_px = centroid;
      blob.weight = 1.0;
      blob.area_px = 1;
      blob.peak = 255;
      blob.min_x = blob.max_x = static_cast<int>(centroid.x());
      blob.min_y = blob.max_y = static_cast<int>(centroid.y());
      blob.major_axis_px = blob.minor_axis_px = 1.0;
      blobs_[c].push_back(blob);
    }
  }
  const std::array<std::int64_t, 2> sequences{sequence, sequence};
  write(FrameMetadata{frame.t_ns, 0, sequence}, blobs_, sequences);
}

void forEachRecordedFrame(const std::string& path, const std::string& option,
                          const std::function<bool(TimeNs, std::span<const std::vector<Blob>>)>& visit) {
  std::vector<std::vector<Blob>> blobs;
  try {
    forEachRecordedBlobs(path, [&](const blobs_t& message) {
      fromBlobs(message, blobs);
      return visit(message.t_ns, blobs);
    });
  } catch (const InputError& error) {
    // Only the log's own errors name the option; the visitor's already do.
    if (error.file() != path) throw;
    throw InputError("command line", option, "blobs:" + path,
                     error.key().empty() ? error.rule() : error.key() + " = " + error.value() + ": " + error.rule());
  }
}

std::vector<BlobFrame> readBlobFrames(const std::string& path, const std::string& option) {
  std::vector<BlobFrame> frames;
  forEachRecordedFrame(path, option, [&](TimeNs t_ns, std::span<const std::vector<Blob>> blobs) {
    if (blobs.size() != 2)
      throw InputError("command line", option, "blobs:" + path,
                       "holds frame sets of " + std::to_string(blobs.size()) + " cameras, not 2");
    BlobFrame& frame = frames.emplace_back();
    frame.t_ns = t_ns;
    for (std::size_t c = 0; c < 2; ++c)
      for (const Blob& blob : blobs[c]) frame.blobs[c].push_back(blob.centroid_px);
    return true;
  });
  if (frames.empty())
    throw InputError("command line", option, "blobs:" + path,
                     std::string("holds no ") + kBlobsChannel + " events (record one with --record or --capture-glove)");
  return frames;
}

std::string blobsLogPath(const std::string& spec, const std::string& option) {
  constexpr std::string_view prefix = "blobs:";
  if (spec.rfind(prefix, 0) != 0 || spec.size() == prefix.size())
    throw InputError("command line", option, spec, "must be blobs:FILE (a recorded blobs log)");
  return spec.substr(prefix.size());
}

}  // namespace fingertrack::calibration
