#pragma once
// blobs: logs for fingertrack-calibrate, in fingertrackd's --record format (the blobs of every
// frame set on kBlobsChannel): the wave's --record, glove and wand captures, and simulated ones.
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "fingertrack/calibration/ball_capture.hpp"
#include "fingertrack/publish/lcm_publisher.hpp"
#include "fingertrack/publish/messages.hpp"

namespace fingertrack::calibration {

/// Writes frame sets as fingertrackd's --record does. `option` names the command-line option in
/// messages. Throws InputError when the file cannot be created.
class BlobsLogWriter {
 public:
  BlobsLogWriter(const std::string& path, const std::string& option);
  ~BlobsLogWriter();
  BlobsLogWriter(const BlobsLogWriter&) = delete;
  BlobsLogWriter& operator=(const BlobsLogWriter&) = delete;

  void write(const FrameMetadata& frame, std::span<const std::vector<Blob>> blobs,
             std::span<const std::int64_t> sequences);
  /// A frame of bare centroids (a simulated capture): one-pixel blobs.
  void write(const BlobFrame& frame, std::int64_t sequence);

 private:
  std::unique_ptr<LcmPublisher> publisher_;
  blobs_t message_{};
  std::vector<std::vector<Blob>> blobs_;
};

/// Calls `visit(t_ns, blobs per camera)` for every recorded frame set until it returns false.
/// Throws InputError(option, "blobs:", path, …) when the file is no LCM log.
void forEachRecordedFrame(const std::string& path, const std::string& option,
                          const std::function<bool(TimeNs, std::span<const std::vector<Blob>>)>& visit);

/// A whole two-camera log as BlobFrames (blob centroids only), for a glove or wand capture.
std::vector<BlobFrame> readBlobFrames(const std::string& path, const std::string& option);

/// "blobs:FILE" → FILE; anything else is refused (only recorded logs are accepted).
std::string blobsLogPath(const std::string& spec, const std::string& option);

}  // namespace fingertrack::calibration
