#pragma once
// Segments the two images of a stereo pair at the same time: the caller does image 0 while a
// persistent worker thread (started once, never per frame) does image 1. When the worker has not
// picked its image up by the time the caller is done with image 0 — the machine is busy and the
// worker was not scheduled — the caller takes it back and segments it itself, so a pair never
// waits for a thread that is not running: the worst case is the sequential time plus a wake-up
// call. Per pair: no allocation once grown, no exceptions; blobs identical to segment().
#include <array>
#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include "fingertrack/vision/segmentation.hpp"

namespace fingertrack {

class PairSegmenter {
 public:
  /// `use_worker` false: both images on the caller's thread (one core, same results).
  explicit PairSegmenter(bool use_worker = true);
  ~PairSegmenter();
  PairSegmenter(const PairSegmenter&) = delete;
  PairSegmenter& operator=(const PairSegmenter&) = delete;

  /// Not thread-safe: one caller (the tracking thread).
  void segment(const ImageView& image0, const ImageView& image1, const SegmentOptions& options,
               std::vector<Blob>& out0, std::vector<Blob>& out1);

  /// Pairs whose image 1 the worker segmented, and pairs the caller took back.
  std::int64_t workerPairs() const { return worker_pairs_.load(std::memory_order_relaxed); }
  std::int64_t takenBackPairs() const { return taken_back_pairs_; }

 private:
  enum State : int { kIdle, kPosted, kTaken, kDone, kStop };

  void work();

  std::atomic<int> state_{kIdle};
  // The job, written by the caller while state_ is kIdle, read by the worker after it moved
  // state_ from kPosted to kTaken.
  ImageView image_;
  const SegmentOptions* options_ = nullptr;
  std::vector<Blob>* out_ = nullptr;
  std::array<SegmentScratch, 2> scratch_;
  std::atomic<std::int64_t> worker_pairs_{0};
  std::int64_t taken_back_pairs_ = 0;
  std::thread worker_;
};

}  // namespace fingertrack
