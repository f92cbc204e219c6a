#pragma once
// `--source replay:DIR`: a replay directory written by `fingertrack-sim render`
// (docs/simulator.md, "Replay directory"). Sets come in frames.csv order; `sequence` is the
// frame index and t_ns the frames.csv time, with a wall offset of 0, so published utime is
// t_ns / 1000 and every message lines up with truth.csv.
#include <string>
#include <vector>

#include "fingertrack/core/validation.hpp"
#include "fingertrack/sources/frame_set_source.hpp"

namespace fingertrack {

struct ReplaySourceOptions {
  /// 0 = as fast as possible (the default offline form), 1 = real time.
  double rate = 0.0;
  int camera_count = 2;

  Violations validate() const;
};

class ReplaySource final : public FrameSetSource {
 public:
  /// Reads frames.csv; throws InputError naming the file, line and rule when it is missing or
  /// malformed, or when a listed PNG does not exist.
  ReplaySource(std::string directory, ReplaySourceOptions options = {});

  TimeNs wallOffsetNs() const override { return 0; }
  std::size_t frameCount() const { return entries_.size(); }

 protected:
  /// A PNG that cannot be decoded or has the wrong size ends the data (logged once by the
  /// daemon as end of data): the real-time path does not throw.
  bool loadNextSet(std::vector<const Image*>& images, SetInfo& info) noexcept override;

 private:
  struct Entry {
    std::int64_t index;
    TimeNs t_ns;
  };
  std::string directory_;
  std::vector<Entry> entries_;
  std::size_t next_ = 0;
  std::vector<Image> images_;
};

}  // namespace fingertrack
