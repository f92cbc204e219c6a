#include "fingertrack/publish/recorded_blobs.hpp"

#include <string_view>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/publish/messages.hpp"

namespace fingertrack {
namespace {

// Encoded sizes, from the generated types themselves, so that a field added to the .lcm files
// moves them too. Each count is the last field before its array (src/lcmtypes/*.lcm), so it is
// the last 4 bytes of its struct's encoding with an empty array.
const std::int64_t kBlobsHeaderBytes = blobs_t{}.getEncodedSize();            // fingerprint .. camera_count
const std::int64_t kCameraHeaderBytes = camera_blobs_t{}._getEncodedSizeNoHash();  // sequence, blob_count
const std::int64_t kBlobBytes = blob_t{}._getEncodedSizeNoHash();
constexpr std::int64_t kCountBytes = 4;

/// LCM encodes big-endian; the caller has checked that the bytes are there.
std::int64_t readBigEndian(std::span<const std::uint8_t> data, std::int64_t offset, int bytes) {
  std::uint64_t value = 0;
  for (int i = 0; i < bytes; ++i) value = (value << 8) | data[static_cast<std::size_t>(offset + i)];
  if (bytes == 4) return static_cast<std::int32_t>(static_cast<std::uint32_t>(value));
  return static_cast<std::int64_t>(value);
}

}  // namespace

void checkBlobsEncoding(std::span<const std::uint8_t> data, const std::string& file,
                        std::int64_t event_index) {
  const std::int64_t size = static_cast<std::int64_t>(data.size());
  const std::string event = "event " + std::to_string(event_index);
  auto fail = [&](const std::string& field, const std::string& value, const std::string& rule) {
    throw InputError(file, event + ": " + field, value, rule);
  };
  auto needs = [&](std::int64_t bytes) {
    return "needs at least " + std::to_string(bytes) + " bytes, the event holds " + std::to_string(size);
  };
  if (size < kBlobsHeaderBytes) fail("datalen", std::to_string(size), needs(kBlobsHeaderBytes));
  if (readBigEndian(data, 0, 8) != blobs_t::getHash())
    fail("fingerprint", std::to_string(readBigEndian(data, 0, 8)), "is not fingertrack.blobs_t's");
  const std::int64_t cameras = readBigEndian(data, kBlobsHeaderBytes - kCountBytes, 4);
  if (cameras < 0) fail("camera_count", std::to_string(cameras), "must not be negative");
  // 64-bit sums cannot overflow: counts are below 2^31, sizes below 2^8.
  std::int64_t minimum = kBlobsHeaderBytes + cameras * kCameraHeaderBytes;
  if (minimum > size) fail("camera_count", std::to_string(cameras), needs(minimum));
  std::int64_t offset = kBlobsHeaderBytes;
  for (std::int64_t c = 0; c < cameras; ++c) {
    const std::string field = "cameras[" + std::to_string(c) + "].blob_count";
    const std::int64_t blobs = readBigEndian(data, offset + kCameraHeaderBytes - kCountBytes, 4);
    if (blobs < 0) fail(field, std::to_string(blobs), "must not be negative");
    minimum += blobs * kBlobBytes;
    if (minimum > size) fail(field, std::to_string(blobs), needs(minimum));
    offset += kCameraHeaderBytes + blobs * kBlobBytes;
  }
}

RecordedBlobsLog::RecordedBlobsLog(const std::string& path)
    : path_(path), log_(lcm_eventlog_create(path.c_str(), "r")) {
  if (log_ == nullptr) throw InputError(path, "", "", "cannot be read as an LCM log");
}

RecordedBlobsLog::~RecordedBlobsLog() {
  if (event_ != nullptr) lcm_eventlog_free_event(event_);
  lcm_eventlog_destroy(log_);
}

const void* RecordedBlobsLog::nextChecked(std::int32_t& size) {
  for (;;) {
    if (event_ != nullptr) lcm_eventlog_free_event(event_);
    event_ = lcm_eventlog_read_next_event(log_);
    if (event_ == nullptr) return nullptr;
    ++event_index_;
    if (std::string_view(event_->channel, static_cast<std::size_t>(event_->channellen)) != kBlobsChannel)
      continue;
    size = event_->datalen;
    checkBlobsEncoding({static_cast<const std::uint8_t*>(event_->data), static_cast<std::size_t>(size)}, path_,
                       event_index_);
    return event_->data;
  }
}

bool RecordedBlobsLog::next(blobs_t& message) {
  std::int32_t size = 0;
  const void* data = nextChecked(size);
  if (data == nullptr) return false;
  if (message.decode(data, 0, size) < 0)
    throw InputError(path_, "event " + std::to_string(event_index_), std::to_string(size) + " bytes",
                     "does not decode as fingertrack.blobs_t");
  return true;
}

std::int64_t RecordedBlobsLog::checkRemaining() {
  std::int64_t count = 0;
  std::int32_t size = 0;
  while (nextChecked(size) != nullptr) ++count;
  return count;
}

void forEachRecordedBlobs(const std::string& path, const std::function<bool(const blobs_t&)>& visit) {
  RecordedBlobsLog log(path);
  blobs_t message{};
  while (log.next(message))
    if (!visit(message)) return;
}

}  // namespace fingertrack
