// Segmentation on arbitrary images: the first bytes choose the size, stride padding and
// threshold, the rest are pixels. Every blob lies inside the image with its centroid inside its
// bounding box, and its sums are finite and consistent.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <vector>

#include "fingertrack/vision/segmentation.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 4) return 0;
  const int width = 1 + data[0] % 64 + (data[1] & 0x3) * 64;
  const int padding = (data[1] >> 2) % 33;
  const int threshold = data[2];
  const std::size_t stride = static_cast<std::size_t>(width + padding);
  const int height = static_cast<int>(std::min<std::size_t>((size - 3) / stride, 256));
  if (height == 0) return 0;
  fingertrack::SegmentOptions options;
  options.threshold = std::clamp(threshold, 0, 254);
  options.min_area_px = 1 + data[3] % 4;
  static fingertrack::SegmentScratch scratch;
  static std::vector<fingertrack::Blob> blobs;
  const fingertrack::ImageView image{data + 3, width, height, static_cast<std::ptrdiff_t>(stride)};
  fingertrack::segment(image, options, scratch, blobs);
  for (const fingertrack::Blob& blob : blobs) {
    const bool inside = blob.min_x >= 0 && blob.min_y >= 0 && blob.max_x < width && blob.max_y < height &&
                        blob.min_x <= blob.max_x && blob.min_y <= blob.max_y;
    const double slack = 1e-9;
    const bool centred = blob.centroid_px.allFinite() && blob.centroid_px.x() >= blob.min_x - slack &&
                         blob.centroid_px.x() <= blob.max_x + slack && blob.centroid_px.y() >= blob.min_y - slack &&
                         blob.centroid_px.y() <= blob.max_y + slack;
    const int box = (blob.max_x - blob.min_x + 1) * (blob.max_y - blob.min_y + 1);
    const bool counted = blob.area_px >= options.min_area_px && blob.area_px <= box &&
                         blob.saturated_px <= blob.area_px && blob.peak > options.threshold && blob.peak <= 255 &&
                         std::isfinite(blob.weight) && blob.weight > 0 && std::isfinite(blob.major_axis_px) &&
                         std::isfinite(blob.minor_axis_px);
    if (!inside || !centred || !counted) std::abort();
  }
  return 0;
}
