#include "fingertrack/aravis/frame_decoding.hpp"

#include <algorithm>
#include <cstring>

namespace fingertrack {

namespace {
constexpr std::uint64_t kLegacyIdRange = 0x10000;
constexpr std::uint64_t kLegacyIdMax = kLegacyIdRange - 1;
/// Ids at most this far behind the last are late buffers; further back, a restarted counter.
constexpr std::uint64_t kLateWindow = 256;
}  // namespace

BlockIdTracker::Step BlockIdTracker::next(std::uint64_t frame_id) noexcept {
  if (frame_id == 0) zero_seen_ = true;
  if (!started_) {
    started_ = true;
    last_id_ = frame_id;
    sequence_ = static_cast<std::int64_t>(frame_id);
    return {sequence_, 0};
  }
  // A buffer Aravis kept waiting for resent packets is handed out after newer ones: an older
  // id, no new frame and no restart (its absence was counted when the newer one came).
  if (frame_id < last_id_ && last_id_ - frame_id <= kLateWindow)
    return {sequence_ - static_cast<std::int64_t>(last_id_ - frame_id), 0};
  std::uint64_t advance = 0;
  const bool legacy_wrap = last_id_ <= kLegacyIdMax && frame_id < last_id_ &&
                           last_id_ - frame_id > kLegacyIdRange / 2;
  if (legacy_wrap) {
    advance = frame_id + kLegacyIdRange - last_id_;
    if (!zero_seen_ && frame_id > 0) --advance;  // 0 is reserved by GigE Vision, not a frame
  } else if (frame_id > last_id_) {
    advance = frame_id - last_id_;
  } else {
    // A repeated or restarted id: resynchronise rather than charge a huge gap.
    advance = 1;
  }
  last_id_ = frame_id;
  sequence_ += static_cast<std::int64_t>(advance);
  return {sequence_, static_cast<std::int64_t>(advance) - 1};
}

StreamLossCounter::Delivered StreamLossCounter::complete(std::uint64_t frame_id) noexcept {
  const BlockIdTracker::Step step = ids_.next(frame_id);
  Delivered delivered;
  delivered.sequence = step.sequence;
  delivered.lost_before = std::max(step.dropped_before, incomplete_since_complete_);
  delivered.never_arrived = std::max<std::int64_t>(0, step.dropped_before - incomplete_since_complete_);
  incomplete_since_complete_ = 0;
  return delivered;
}

bool copyMonoToGrey8(const void* data, std::size_t size_bytes, int width_px, int height_px,
                     std::ptrdiff_t stride_bytes, int bits_per_pixel, Image& out) noexcept {
  if (data == nullptr || width_px <= 0 || height_px <= 0 || bits_per_pixel < 8 ||
      bits_per_pixel > 16)
    return false;
  const std::ptrdiff_t bytes_per_pixel = bits_per_pixel > 8 ? 2 : 1;
  const std::ptrdiff_t row_bytes = bytes_per_pixel * width_px;
  if (stride_bytes < row_bytes) return false;
  const std::size_t needed =
      static_cast<std::size_t>(stride_bytes * (height_px - 1) + row_bytes);
  if (size_bytes < needed) return false;

  out.width_px = width_px;
  out.height_px = height_px;
  out.pixels.resize(static_cast<std::size_t>(width_px) * static_cast<std::size_t>(height_px));
  const auto* src = static_cast<const std::uint8_t*>(data);
  if (bytes_per_pixel == 1) {
    if (stride_bytes == row_bytes) {
      std::memcpy(out.pixels.data(), src, out.pixels.size());
    } else {
      for (int r = 0; r < height_px; ++r)
        std::memcpy(out.row(r), src + r * stride_bytes, static_cast<std::size_t>(width_px));
    }
    return true;
  }
  const int shift = bits_per_pixel - 8;
  for (int r = 0; r < height_px; ++r) {
    const std::uint8_t* in = src + r * stride_bytes;
    std::uint8_t* dst = out.row(r);
    for (int c = 0; c < width_px; ++c) {
      // PFNC Mono10..16 are little endian; bits above the format's width (there should be
      // none) saturate instead of wrapping.
      const unsigned value = static_cast<unsigned>(in[2 * c]) |
                             (static_cast<unsigned>(in[2 * c + 1]) << 8);
      dst[c] = static_cast<std::uint8_t>(std::min(value >> shift, 255u));
    }
  }
  return true;
}

}  // namespace fingertrack
