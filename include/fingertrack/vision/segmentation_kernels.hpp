#pragma once
// The instruction sets segment() can scan rows with. segment() times the supported ones on its
// first frames and keeps the fastest (segment_kernel.hpp); tests and fingertrack-bench force each
// one to compare them with each other bit for bit and in time. Every kernel finds exactly the
// same runs, so the blobs do not depend on the machine.
#include <vector>

#include "fingertrack/vision/segment_kernel.hpp"
#include "fingertrack/vision/segmentation.hpp"

namespace fingertrack {

bool segmentKernelSupported(SegmentKernel kernel);
/// The widest supported kernel: what an unsupported kernel asked for is replaced by.
SegmentKernel widestSegmentKernel();
/// "scalar", "avx2", "avx512", "auto".
const char* segmentKernelName(SegmentKernel kernel);

/// segment() with the row scan of `kernel` (kAuto: as segment(), the scratch's trials choose);
/// an unsupported kernel is replaced by the widest supported one, so the call is always safe.
void segmentWith(SegmentKernel kernel, const ImageView& image, const SegmentOptions& options,
                 SegmentScratch& scratch, std::vector<Blob>& out);

}  // namespace fingertrack
