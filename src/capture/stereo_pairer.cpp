#include "fingertrack/capture/stereo_pairer.hpp"

#include <algorithm>
#include <cmath>

namespace fingertrack {

const char* toString(PairClock clock) {
  return clock == PairClock::kDevice ? "device" : "host";
}

Violations StereoPairerOptions::validate() const {
  Checks checks;
  checks.require(camera_count >= 2 && camera_count <= kMaxCameras, "camera_count",
                 std::to_string(camera_count),
                 "must be in [2, " + std::to_string(kMaxCameras) + "]");
  checks.require(frame_period_ns >= 0, "frame_period_ns", std::to_string(frame_period_ns),
                 "must be >= 0 (0: estimated)");
  checks.require(tolerance_ns >= 0, "tolerance_ns", std::to_string(tolerance_ns),
                 "must be >= 0 (0: automatic)");
  checks.require(tolerance_ns == 0 || frame_period_ns == 0 || 2 * tolerance_ns < frame_period_ns,
                 "tolerance_ns", std::to_string(tolerance_ns),
                 "must be < half of frame_period_ns");
  checks.require(max_tolerance_ns > 0, "max_tolerance_ns", std::to_string(max_tolerance_ns),
                 "must be > 0");
  checks.require(pending_per_camera >= 1 && pending_per_camera <= StereoPairer::kMaxPending,
                 "pending_per_camera", std::to_string(pending_per_camera),
                 "must be in [1, " + std::to_string(StereoPairer::kMaxPending) + "]");
  checks.atLeast("desync_window_frames", desync_window_frames, 1);
  checks.require(desync_skew_fraction > 0.0 && desync_skew_fraction <= 1.0,
                 "desync_skew_fraction", formatValue(desync_skew_fraction), "must be in (0, 1]");
  checks.inRange("min_paired_fraction", min_paired_fraction, 0.0, 1.0);
  checks.atLeast("slip_confirm_sets", slip_confirm_sets, 1);
  return checks.take();
}

CameraFrame* StereoPairer::Pending::popFront() {
  CameraFrame* frame = front();
  head = (head + 1) % kMaxPending;
  --size;
  return frame;
}

void StereoPairer::Pending::pushBack(CameraFrame* frame) {
  ring[static_cast<size_t>((head + size) % kMaxPending)] = frame;
  ++size;
}

StereoPairer::StereoPairer(FramePool& pool, StereoPairerOptions options)
    : pool_(pool), options_(options) {
  throwIfInvalid("StereoPairerOptions", options_.validate());
  period_ns_ = options_.frame_period_ns;
  status_.frame_period_ns = period_ns_;
  status_.tolerance_ns = toleranceNs();
}

TimeNs StereoPairer::toleranceNs() const {
  if (options_.tolerance_ns > 0) return options_.tolerance_ns;
  if (period_ns_ > 0) return std::min(period_ns_ / 4, options_.max_tolerance_ns);
  return options_.max_tolerance_ns;
}

TimeNs StereoPairer::pairTime(const CameraFrame& frame) const noexcept {
  return options_.pair_clock == PairClock::kDevice ? frame.device_t_ns : frame.t_ns;
}

void StereoPairer::dropFront(CameraIndex camera) {
  pool_.release(pending_[static_cast<size_t>(camera)].popFront());
  ++status_.dropped[static_cast<size_t>(camera)];
}

void StereoPairer::updatePeriod(const CameraFrame& frame) {
  const auto c = static_cast<size_t>(frame.camera);
  const TimeNs t = pairTime(frame);
  if (options_.frame_period_ns == 0 && has_last_[c] && t > last_t_[c]) {
    // Per sequence step, so that frames lost in between do not look like a slower camera; a
    // source without sequence numbers counts every frame as one step.
    const std::int64_t steps = std::max<std::int64_t>(frame.sequence - last_sequence_[c], 1);
    intervals_[static_cast<size_t>(interval_next_)] = (t - last_t_[c]) / steps;
    interval_next_ = (interval_next_ + 1) % kPeriodSamples;
    interval_count_ = std::min(interval_count_ + 1, kPeriodSamples);
    std::array<TimeNs, kPeriodSamples> sorted = intervals_;
    auto end = sorted.begin() + interval_count_, mid = sorted.begin() + interval_count_ / 2;
    std::nth_element(sorted.begin(), mid, end);
    period_ns_ = *mid;
    status_.frame_period_ns = period_ns_;
    status_.tolerance_ns = toleranceNs();
  }
  has_last_[c] = true;
  last_t_[c] = t;
  last_sequence_[c] = frame.sequence;
}

void StereoPairer::measureSkew(const CameraFrame& frame) {
  const auto c = static_cast<size_t>(frame.camera);
  if (c == 0 || !has_last_[0] || period_ns_ <= 0) return;
  // Camera 0's latest frame may be the partner, the one before or the one after it; folding the
  // offset into ±½ period measures the phase between the cameras either way.
  const double period = static_cast<double>(period_ns_);
  double offset = std::remainder(static_cast<double>(pairTime(frame) - last_t_[0]), period);
  if (offset >= period / 2) offset -= period;
  window_offset_sum_[c] += offset;
  ++window_offset_count_[c];
}

void StereoPairer::finishWindowIfDue() {
  const int n = options_.camera_count;
  if (window_frames_ < static_cast<std::int64_t>(options_.desync_window_frames) * n) return;
  const double tolerance = static_cast<double>(toleranceNs());
  bool skewed = false;
  for (int c = 0; c < n; ++c) {
    const auto i = static_cast<size_t>(c);
    const double mean =
        window_offset_count_[i] > 0 ? window_offset_sum_[i] / window_offset_count_[i] : 0.0;
    status_.skew_ns[i] = static_cast<TimeNs>(std::llround(mean));
    skewed = skewed || std::abs(mean) > options_.desync_skew_fraction * tolerance;
    window_offset_sum_[i] = 0.0;
    window_offset_count_[i] = 0;
  }
  status_.paired_fraction =
      static_cast<double>(window_sets_ * n) / static_cast<double>(window_frames_);
  status_.desync = skewed || status_.paired_fraction < options_.min_paired_fraction;
  ++status_.windows;
  window_frames_ = 0;
  window_sets_ = 0;
}

bool StereoPairer::sequencesAgree(const FrameSet& set) {
  const int n = set.camera_count;
  const std::int64_t sequence0 = set.frames[0]->sequence;
  if (!have_offsets_) {
    for (int c = 1; c < n; ++c)
      sequence_offset_[static_cast<size_t>(c)] = set.frames[static_cast<size_t>(c)]->sequence - sequence0;
    have_offsets_ = true;
    return true;
  }
  bool same = true, same_as_candidate = candidate_sets_ > 0;
  for (int c = 1; c < n; ++c) {
    const auto i = static_cast<size_t>(c);
    const std::int64_t offset = set.frames[i]->sequence - sequence0;
    same = same && offset == sequence_offset_[i];
    same_as_candidate = same_as_candidate && offset == candidate_offset_[i];
  }
  if (same) {
    candidate_sets_ = 0;
    return true;
  }
  if (candidate_sets_ == 0) {
    // A new slip: counted once per camera whose offset moved, however long it takes to confirm.
    for (int c = 1; c < n; ++c) {
      const auto i = static_cast<size_t>(c);
      candidate_offset_[i] = set.frames[i]->sequence - sequence0;
      if (candidate_offset_[i] != sequence_offset_[i]) ++status_.slips[i];
    }
  } else if (!same_as_candidate) {
    for (int c = 1; c < n; ++c)
      candidate_offset_[static_cast<size_t>(c)] = set.frames[static_cast<size_t>(c)]->sequence - sequence0;
    candidate_sets_ = 0;
  }
  if (++candidate_sets_ < options_.slip_confirm_sets) return false;
  sequence_offset_ = candidate_offset_;
  candidate_sets_ = 0;
  return true;
}

bool StereoPairer::emit(FrameSet& completed) {
  const int n = options_.camera_count;
  completed.camera_count = n;
  const TimeNs t0 = pending_[0].front()->t_ns;
  TimeNs earliest = t0, latest = t0, arrival = 0;
  std::int64_t sum_offsets = 0;
  for (int c = 0; c < n; ++c) {
    CameraFrame* frame = pending_[static_cast<size_t>(c)].popFront();
    completed.frames[static_cast<size_t>(c)] = frame;
    earliest = std::min(earliest, frame->t_ns);
    latest = std::max(latest, frame->t_ns);
    arrival = c == 0 ? frame->arrival_t_ns : std::max(arrival, frame->arrival_t_ns);
    sum_offsets += frame->t_ns - t0;
  }
  for (int c = n; c < kMaxCameras; ++c) completed.frames[static_cast<size_t>(c)] = nullptr;
  completed.t_ns = t0 + sum_offsets / n;
  completed.skew_ns = latest - earliest;
  completed.arrival_t_ns = arrival;
  if (!sequencesAgree(completed)) {
    ++status_.held_back;
    for (int c = 0; c < n; ++c) pool_.release(completed.frames[static_cast<size_t>(c)]);
    return false;
  }
  completed.index = status_.sets++;
  ++window_sets_;
  return true;
}

bool StereoPairer::push(CameraFrame* frame, FrameSet& completed) noexcept {
  if (frame == nullptr) return false;
  std::lock_guard lock(mutex_);
  const int n = options_.camera_count;
  if (frame->camera < 0 || frame->camera >= n) {
    ++status_.invalid;
    pool_.release(frame);
    return false;
  }
  if (options_.pair_clock == PairClock::kDevice && frame->device_t_ns == kNoDeviceTime) {
    ++status_.no_device_time;
    pool_.release(frame);
    return false;
  }
  const CameraIndex camera = frame->camera;
  const auto mine_index = static_cast<size_t>(camera);
  Pending& mine = pending_[mine_index];
  ++status_.frames[mine_index];
  ++window_frames_;
  const TimeNs t = pairTime(*frame);
  if (has_last_[mine_index] && period_ns_ > 0 && t > last_t_[mine_index]) {
    const std::int64_t steps = std::max<std::int64_t>(frame->sequence - last_sequence_[mine_index], 1);
    if (t - last_t_[mine_index] > (steps + kMaxLeapPeriods) * period_ns_) ++status_.time_jumps[mine_index];
  }
  // Pairing relies on each camera's times increasing; after a jump back (a clock re-mapped)
  // the waiting frames belong to another timeline.
  if (has_last_[mine_index] && t <= last_t_[mine_index]) {
    ++status_.time_jumps[mine_index];
    while (mine.size > 0) dropFront(camera);
  }
  updatePeriod(*frame);
  measureSkew(*frame);
  if (mine.size == options_.pending_per_camera) dropFront(camera);
  mine.pushBack(frame);

  bool emitted = false;
  const TimeNs tolerance = toleranceNs();
  while (!emitted) {
    CameraIndex oldest = 0;
    TimeNs earliest = 0, latest = 0;
    bool all_waiting = true;
    for (int c = 0; c < n && all_waiting; ++c) {
      const Pending& queue = pending_[static_cast<size_t>(c)];
      if (queue.size == 0) {
        all_waiting = false;
        break;
      }
      const TimeNs front_t = pairTime(*queue.front());
      if (c == 0 || front_t < earliest) {
        earliest = front_t;
        oldest = c;
      }
      if (c == 0 || front_t > latest) latest = front_t;
    }
    if (!all_waiting) break;
    if (latest - earliest <= tolerance) {
      emitted = emit(completed);
    } else {
      // The camera with the latest front frame only delivers later frames from now on, so the
      // oldest front frame is out of everyone's reach.
      dropFront(oldest);
    }
  }
  finishWindowIfDue();
  return emitted;
}

void StereoPairer::flush() noexcept {
  std::lock_guard lock(mutex_);
  for (int c = 0; c < options_.camera_count; ++c) {
    while (pending_[static_cast<size_t>(c)].size > 0) dropFront(c);
  }
}

PairingStatus StereoPairer::status() const noexcept {
  std::lock_guard lock(mutex_);
  return status_;
}

}  // namespace fingertrack
