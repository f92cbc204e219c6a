#pragma once
// The instruction sets segment() can scan rows with. segment() uses the fastest one the CPU
// supports, chosen once at run time; tests and fingertrack-bench force each one to compare them
// with each other bit for bit and in time. Every kernel finds exactly the same runs, so the
// blobs do not depend on the machine.
#include <vector>

#include "fingertrack/vision/segmentation.hpp"

namespace fingertrack {

enum class SegmentKernel {
  /// The fastest supported kernel (what segment() uses).
  kAuto,
  /// Portable: eight pixels per 64-bit word (SWAR).
  kScalar,
  /// 128 pixels per step, 32-byte vectors.
  kAvx2,
  /// 128 pixels per step, 64-byte vectors, masked loads for the row's tail.
  kAvx512,
};

bool segmentKernelSupported(SegmentKernel kernel);
/// What kAuto resolves to on this CPU.
SegmentKernel bestSegmentKernel();
/// "scalar", "avx2", "avx512", "auto".
const char* segmentKernelName(SegmentKernel kernel);

/// segment() with the row scan of `kernel`; an unsupported kernel is replaced by the best
/// supported one (so the call is always safe).
void segmentWith(SegmentKernel kernel, const ImageView& image, const SegmentOptions& options,
                 SegmentScratch& scratch, std::vector<Blob>& out);

}  // namespace fingertrack
