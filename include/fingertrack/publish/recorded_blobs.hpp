#pragma once
// The one reader of recorded blobs logs (--record, --record-glove, the blobs: source): the
// FINGERTRACK_BLOBS events of an LCM event log, each decoded into a blobs_t.
//
// The lcm-gen decoder resizes its arrays to the counts it reads before it looks whether the bytes
// are there, so one corrupt count in a log would make it allocate what the count claims (tens of
// GB, or std::length_error for a negative one). Every event is checked first: its fingerprint,
// and every count against the bytes the event holds (the minimum encoded size the counts imply,
// from the sizes of the generated types). A broken event is refused as bad input, one line:
//   FILE: event N: FIELD = VALUE: RULE
// Events on other channels (poses, status, grab events) are skipped without being looked at.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <span>
#include <string>

#include <lcm/eventlog.h>

#include "fingertrack/blobs_t.hpp"

namespace fingertrack {

/// Throws InputError(file, "event N: FIELD", value, rule) for the first rule the encoded blobs_t in
/// data breaks: a foreign fingerprint, a negative count, or counts that need more bytes than data
/// holds. Reads only the counts, allocates nothing; blobs_t::decode is then safe on data.
void checkBlobsEncoding(std::span<const std::uint8_t> data, const std::string& file,
                        std::int64_t event_index);

class RecordedBlobsLog {
 public:
  /// Throws InputError(path, "", "", "cannot be read as an LCM log").
  explicit RecordedBlobsLog(const std::string& path);
  ~RecordedBlobsLog();
  RecordedBlobsLog(const RecordedBlobsLog&) = delete;
  RecordedBlobsLog& operator=(const RecordedBlobsLog&) = delete;

  /// Decodes the next FINGERTRACK_BLOBS event into message; false at the end of the log (message
  /// untouched). Throws InputError (checkBlobsEncoding) for an event that fails the checks or does
  /// not decode.
  bool next(blobs_t& message);

  /// The checks of next() on every remaining event, without decoding; returns how many
  /// FINGERTRACK_BLOBS events there were. For refusing a log before a run starts.
  std::int64_t checkRemaining();

  const std::string& path() const { return path_; }
  /// 0-based index among all the log's events (every channel) of the event next() returned last.
  std::int64_t eventIndex() const { return event_index_; }

 private:
  /// The next FINGERTRACK_BLOBS event's bytes, checked; nullptr at the end. Valid until the next call.
  const void* nextChecked(std::int32_t& size);

  std::string path_;
  lcm_eventlog_t* log_ = nullptr;
  lcm_eventlog_event_t* event_ = nullptr;
  std::int64_t event_index_ = -1;
};

/// Every FINGERTRACK_BLOBS event of the log at path, decoded, in order, until visit returns false.
/// The message is reused from event to event.
void forEachRecordedBlobs(const std::string& path, const std::function<bool(const blobs_t&)>& visit);

}  // namespace fingertrack
