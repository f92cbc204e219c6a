#include "blobs_log.hpp"

#include <lcm/eventlog.h>

#include <filesystem>
#include <string_view>

#include "fingertrack/core/input_error.hpp"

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
  lcm_eventlog_t* log = lcm_eventlog_create(path.c_str(), "r");
  if (log == nullptr) throw InputError("command line", option, "blobs:" + path, "cannot be read as an LCM log");
  blobs_t message{};
  std::vector<std::vector<Blob>> blobs;
  bool more = true;
  while (more) {
    lcm_eventlog_event_t* event = lcm_eventlog_read_next_event(log);
    if (event == nullptr) break;
    if (std::string_view(event->channel, static_cast<std::size_t>(event->channellen)) == kBlobsChannel &&
        message.decode(event->data, 0, static_cast<int>(event->datalen)) > 0) {
      fromBlobs(message, blobs);
      more = visit(message.t_ns, blobs);
    }
    lcm_eventlog_free_event(event);
  }
  lcm_eventlog_destroy(log);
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
