#pragma once
// The row-scan kernels of segment() and how segment() picks one. Every kernel finds exactly the
// same runs, so the choice changes only the time a frame takes, never the blobs.
#include <array>
#include <cstdint>

namespace fingertrack {

enum class SegmentKernel {
  /// What segment() uses: the fastest supported kernel as timed on the frames themselves
  /// (SegmentKernelTrials).
  kAuto,
  /// Portable: eight pixels per 64-bit word (SWAR).
  kScalar,
  /// 128 pixels per step, 32-byte vectors.
  kAvx2,
  /// 128 pixels per step, 64-byte vectors, masked loads for the row's tail.
  kAvx512,
};

/// Times the supported SIMD kernels against each other on the first frames a scratch segments,
/// taking turns, and settles on the one with the lowest median time. The ranking is a property
/// of the host, not of the code: on a cold 1280 × 1024 frame the same binary's AVX-512 kernel
/// was 25 % faster than its AVX2 kernel on one host and 19 % slower on another, while a frame in
/// cache ranks them differently again, so neither CPUID nor a warm start-up test can decide
/// it. The frames timed are the camera's own, from the memory they really come from.
/// A plain value: no clock, no allocation; the caller times each frame and reports it.
class SegmentKernelTrials {
 public:
  /// Frames timed per candidate; the median of an odd count is one of the samples.
  static constexpr int kTrialsPerKernel = 9;

  /// The candidates are the SIMD kernels the CPU supports (the scalar kernel when it has none);
  /// with one candidate it is settled from the start.
  SegmentKernelTrials();
  /// For tests: candidates given explicitly (1 or 2 of them, in turn order).
  SegmentKernelTrials(SegmentKernel first, SegmentKernel second);
  explicit SegmentKernelTrials(SegmentKernel only);

  bool settled() const { return settled_; }
  /// The kernel for the next frame: the settled one, or the candidate whose turn it is.
  SegmentKernel next() const;
  /// The time the frame segmented with next() took; ignored once settled.
  void record(std::int64_t duration_ns);
  /// Median of the times recorded for candidate `index` so far (0 when none).
  std::int64_t medianNs(int index) const;
  int candidateCount() const { return candidate_count_; }
  SegmentKernel candidate(int index) const { return candidates_[static_cast<std::size_t>(index)]; }

 private:
  std::array<SegmentKernel, 2> candidates_{};
  int candidate_count_ = 0;
  std::array<std::array<std::int64_t, kTrialsPerKernel>, 2> samples_ns_{};
  std::array<int, 2> sample_count_{};
  int turn_ = 0;
  bool settled_ = false;
  SegmentKernel chosen_ = SegmentKernel::kScalar;
};

}  // namespace fingertrack
