#include "fingertrack/vision/pair_segmenter.hpp"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace fingertrack {
namespace {

void cpuRelax() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#endif
}

/// How long the caller spins for the worker's result before it sleeps: about the time the
/// worker needs for a 1280 × 1024 frame, so that the common case never enters the kernel.
constexpr int kSpinsBeforeSleeping = 20'000;

}  // namespace

PairSegmenter::PairSegmenter(bool use_worker) {
  if (use_worker) worker_ = std::thread([this] { work(); });
}

PairSegmenter::~PairSegmenter() {
  if (!worker_.joinable()) return;
  state_.store(kStop, std::memory_order_release);
  state_.notify_all();
  worker_.join();
}

void PairSegmenter::segment(const ImageView& image0, const ImageView& image1,
                            const SegmentOptions& options, std::vector<Blob>& out0,
                            std::vector<Blob>& out1) {
  if (!worker_.joinable()) {
    fingertrack::segment(image0, options, scratch_[0], out0);
    fingertrack::segment(image1, options, scratch_[1], out1);
    return;
  }
  image_ = image1;
  options_ = &options;
  out_ = &out1;
  state_.store(kPosted, std::memory_order_release);
  state_.notify_one();
  fingertrack::segment(image0, options, scratch_[0], out0);

  int expected = kPosted;
  if (state_.compare_exchange_strong(expected, kIdle, std::memory_order_acquire)) {
    ++taken_back_pairs_;
    fingertrack::segment(image1, options, scratch_[1], out1);
    return;
  }
  for (int spin = 0; state_.load(std::memory_order_acquire) == kTaken; ++spin) {
    if (spin < kSpinsBeforeSleeping) {
      cpuRelax();
    } else {
      state_.wait(kTaken, std::memory_order_acquire);
    }
  }
  state_.store(kIdle, std::memory_order_relaxed);
}

void PairSegmenter::work() {
  for (;;) {
    int state = state_.load(std::memory_order_acquire);
    while (state != kPosted && state != kStop) {
      state_.wait(state, std::memory_order_acquire);
      state = state_.load(std::memory_order_acquire);
    }
    if (state == kStop) return;
    // The caller may take the job back at any moment until this exchange succeeds.
    if (!state_.compare_exchange_strong(state, kTaken, std::memory_order_acquire)) continue;
    fingertrack::segment(image_, *options_, scratch_[1], *out_);
    worker_pairs_.fetch_add(1, std::memory_order_relaxed);
    state_.store(kDone, std::memory_order_release);
    state_.notify_all();
  }
}

}  // namespace fingertrack
