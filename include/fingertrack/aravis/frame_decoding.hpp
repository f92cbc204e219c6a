#pragma once
// The per-frame arithmetic of the Aravis backend that needs no camera: block id unwrapping and
// the conversion of Mono pixel formats to 8-bit grey. Separate so tests check it exhaustively.
#include <cstddef>
#include <cstdint>

#include "fingertrack/core/image.hpp"

namespace fingertrack {

/// Turns the device's frame ids into a monotonic sequence and counts the frames skipped.
/// GigE Vision 1.x block ids are 16 bit and skip 0 on wrap (65535 → 1); GigE Vision 2 extended
/// ids and USB3 Vision ids are 64 bit. A camera that does send id 0 after a wrap (Aravis's own
/// fake camera) is recognised by it and not charged a dropped frame. An id a little behind the
/// last (a buffer that waited for resends) gets its own place in the sequence, no drop.
class BlockIdTracker {
 public:
  struct Step {
    std::int64_t sequence = 0;
    std::int64_t dropped_before = 0;
  };
  Step next(std::uint64_t frame_id) noexcept;

 private:
  bool started_ = false;
  bool zero_seen_ = false;
  std::uint64_t last_id_ = 0;
  std::int64_t sequence_ = 0;
};

/// What a stream lost, counted from the block ids of its complete buffers only, because a
/// buffer that is not complete may carry an id that is not its frame's: Aravis's unfilled
/// buffers carry 0, and against arv-fake-gv-camera's first id, 65,401, one of them at the start
/// of a stream made a run report 65,400 frames dropped in 8 s at 10 fps. (The source skips
/// unfilled buffers before they get here; this keeps any other damaged buffer's id — a wrong
/// packet id, an aborted or mis-sized buffer — out of the count too.) The incomplete buffers
/// between two complete ones are part of the gap in their ids, and are counted apart from the
/// frames that never arrived.
class StreamLossCounter {
 public:
  struct Delivered {
    /// Of the frame, on the stream's own counter (BlockIdTracker).
    std::int64_t sequence = 0;
    /// Frames lost since the previous complete one, incomplete or never arrived.
    std::int64_t lost_before = 0;
    /// Of those, the ones that never arrived at all.
    std::int64_t never_arrived = 0;
  };
  void incomplete() noexcept { ++incomplete_since_complete_; }
  Delivered complete(std::uint64_t frame_id) noexcept;

 private:
  BlockIdTracker ids_;
  std::int64_t incomplete_since_complete_ = 0;
};

/// Copies an unpacked little-endian Mono image (8 to 16 bits per pixel in 1 or 2 bytes, rows
/// `stride_bytes` apart) into `out`, reusing its memory. Formats wider than 8 bits keep their
/// top 8 bits: v >> (bits − 8), so Mono16 gives v / 256 and Mono12 v / 16, full scale to full
/// scale. False (and `out` untouched) when `size_bytes` cannot hold the image.
bool copyMonoToGrey8(const void* data, std::size_t size_bytes, int width_px, int height_px,
                     std::ptrdiff_t stride_bytes, int bits_per_pixel, Image& out) noexcept;

}  // namespace fingertrack
