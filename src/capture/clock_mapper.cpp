#include "fingertrack/capture/clock_mapper.hpp"

#include <algorithm>
#include <cmath>

#include "fingertrack/capture/frame_source.hpp"

namespace fingertrack {
namespace {

/// Residuals this far above the median (in robust σ) belong to segments whose every frame was
/// delayed (a stall), not to the envelope.
constexpr double kRejectSigmas = 5.0;
/// The rejection threshold never goes below this: segment minima scatter by a few µs even when
/// the MAD of a short window happens to be tiny.
constexpr double kRejectFloorNs = 20'000.0;
constexpr double kMadToSigma = 1.4826;

struct Line {
  double centre = 0.0;
  double value_at_centre = 0.0;
  double slope = 0.0;
};

/// Least squares through the points whose `keep` flag is set; false when they do not span x.
template <class Points, class Keep>
bool fitLine(const Points& points, int count, const Keep& keep, Line& line) {
  double sum_x = 0.0, sum_y = 0.0;
  int n = 0;
  for (int i = 0; i < count; ++i) {
    if (!keep[static_cast<size_t>(i)]) continue;
    sum_x += points[static_cast<size_t>(i)].x;
    sum_y += points[static_cast<size_t>(i)].y;
    ++n;
  }
  if (n < 2) return false;
  const double mean_x = sum_x / n, mean_y = sum_y / n;
  double sxx = 0.0, sxy = 0.0;
  for (int i = 0; i < count; ++i) {
    if (!keep[static_cast<size_t>(i)]) continue;
    const double dx = points[static_cast<size_t>(i)].x - mean_x;
    sxx += dx * dx;
    sxy += dx * (points[static_cast<size_t>(i)].y - mean_y);
  }
  if (!(sxx > 0.0)) return false;
  line = {mean_x, mean_y, sxy / sxx};
  return std::isfinite(line.slope);
}

}  // namespace

Violations ClockMapperOptions::validate() const {
  Checks checks;
  checks.require(segment_ns >= 1'000'000, "segment_ns", std::to_string(segment_ns),
                 "must be >= 1 ms");
  checks.require(window_segments >= 2 && window_segments <= ClockMapper::kMaxSegments,
                 "window_segments", std::to_string(window_segments),
                 "must be in [2, " + std::to_string(ClockMapper::kMaxSegments) + "]");
  checks.require(min_segments >= 2 && min_segments <= window_segments, "min_segments",
                 std::to_string(min_segments), "must be in [2, window_segments]");
  checks.require(min_latency_ns >= 0, "min_latency_ns", std::to_string(min_latency_ns),
                 "must be >= 0");
  checks.require(max_early_ns > 0, "max_early_ns", std::to_string(max_early_ns), "must be > 0");
  checks.require(max_late_ns > max_early_ns, "max_late_ns", std::to_string(max_late_ns),
                 "must be > max_early_ns");
  checks.atLeast("jump_frames", jump_frames, 1);
  checks.positive("max_drift_ppm", max_drift_ppm);
  return checks.take();
}

ClockMapper::ClockMapper(ClockMapperOptions options) : options_(options) {
  throwIfInvalid("ClockMapperOptions", options_.validate());
}

double ClockMapper::driftPpm() const noexcept {
  // A device that seems to stand still against the host reports a huge but finite drift.
  const double host_per_device = 1.0 + drift_;
  return host_per_device > 1e-6 ? -drift_ / host_per_device * 1e6 : 1e12;
}

bool ClockMapper::ready() const noexcept {
  return fitted_segments_ >= options_.min_segments &&
         std::abs(driftPpm()) <= options_.max_drift_ppm;
}

ClockMapper::Point ClockMapper::relative(std::int64_t device_t_ns,
                                         TimeNs host_arrival_ns) const noexcept {
  const std::int64_t dx = device_t_ns - device_ref_;
  return {static_cast<double>(dx),
          static_cast<double>((host_arrival_ns - arrival_ref_) - dx)};
}

void ClockMapper::restart(std::int64_t device_t_ns, TimeNs host_arrival_ns) noexcept {
  device_ref_ = device_t_ns;
  arrival_ref_ = host_arrival_ns;
  last_device_ = device_t_ns;
  segment_start_x_ = 0.0;
  segment_has_point_ = true;
  segment_best_ = {0.0, 0.0};
  segment_count_ = 0;
  segment_head_ = 0;
  offset_ = 0.0;
  drift_ = 0.0;
  x_centre_ = 0.0;
  fitted_segments_ = 0;
  impossible_in_row_ = 0;
  observations_ = 1;
  started_ = true;
}

void ClockMapper::observe(std::int64_t device_t_ns, TimeNs host_arrival_ns) noexcept {
  if (device_t_ns == kNoDeviceTime) return;
  if (!started_) {
    restart(device_t_ns, host_arrival_ns);
    return;
  }
  if (device_t_ns <= last_device_) {
    // A steady device clock never repeats or goes back: the camera reset its counter.
    if (device_t_ns == last_device_) {
      ++rejected_;
      return;
    }
    ++resets_;
    restart(device_t_ns, host_arrival_ns);
    return;
  }
  const Point p = relative(device_t_ns, host_arrival_ns);
  const double residual = p.y - envelope(p.x);
  if (residual < -static_cast<double>(options_.max_early_ns) ||
      residual > static_cast<double>(options_.max_late_ns)) {
    ++rejected_;
    if (++impossible_in_row_ >= options_.jump_frames) {
      ++resets_;
      restart(device_t_ns, host_arrival_ns);
    }
    return;
  }
  impossible_in_row_ = 0;
  last_device_ = device_t_ns;
  ++observations_;

  if (p.x - segment_start_x_ >= static_cast<double>(options_.segment_ns)) {
    closeSegment();
    segment_start_x_ = p.x;
    segment_has_point_ = false;
  }
  // Compared with the drift removed, so that within a segment the earliest pair is not favoured
  // just because the clocks drifted apart less by then.
  if (!segment_has_point_ || p.y - drift_ * p.x < segment_best_.y - drift_ * segment_best_.x) {
    segment_best_ = p;
    segment_has_point_ = true;
  }
  if (fitted_segments_ == 0 && p.y < offset_) offset_ = p.y;
}

void ClockMapper::closeSegment() noexcept {
  if (!segment_has_point_) return;
  const int capacity = options_.window_segments;
  const int slot = (segment_head_ + segment_count_) % capacity;
  segments_[static_cast<size_t>(slot)] = segment_best_;
  if (segment_count_ < capacity) {
    ++segment_count_;
  } else {
    segment_head_ = (segment_head_ + 1) % capacity;
  }
  fit();
}

void ClockMapper::fit() noexcept {
  const int n = segment_count_;
  if (n < 2) {
    // One segment: its lowest pair is the best offset there is.
    if (n == 1) offset_ = std::min(offset_, segments_[static_cast<size_t>(segment_head_)].y);
    return;
  }
  std::array<Point, kMaxSegments> points;
  for (int i = 0; i < n; ++i) {
    points[static_cast<size_t>(i)] =
        segments_[static_cast<size_t>((segment_head_ + i) % options_.window_segments)];
  }
  std::array<bool, kMaxSegments> keep, lower;
  keep.fill(true);
  std::array<double, kMaxSegments> residuals, scratch;
  Line line;
  auto computeResiduals = [&] {
    for (int i = 0; i < n; ++i) {
      const Point& p = points[static_cast<size_t>(i)];
      residuals[static_cast<size_t>(i)] =
          p.y - (line.value_at_centre + line.slope * (p.x - line.centre));
    }
  };
  auto median = [&](int count) {
    auto begin = scratch.begin(), mid = begin + count / 2, end = begin + count;
    std::nth_element(begin, mid, end);
    return *mid;
  };
  if (!fitLine(points, n, keep, line)) return;

  // Segments whose minimum still sits far above the others were stalls: leave them out.
  computeResiduals();
  std::copy_n(residuals.begin(), n, scratch.begin());
  const double med = median(n);
  for (int i = 0; i < n; ++i) {
    scratch[static_cast<size_t>(i)] = std::abs(residuals[static_cast<size_t>(i)] - med);
  }
  const double limit = med + std::max(kRejectSigmas * kMadToSigma * median(n), kRejectFloorNs);
  int kept = 0;
  for (int i = 0; i < n; ++i) {
    keep[static_cast<size_t>(i)] = residuals[static_cast<size_t>(i)] <= limit;
    if (keep[static_cast<size_t>(i)]) scratch[static_cast<size_t>(kept++)] = residuals[static_cast<size_t>(i)];
  }
  if (!fitLine(points, n, keep, line)) return;

  // The slope from the lower half of the minima: they scatter less than all of them (the
  // minimum delays are exponential too), and they are the envelope.
  computeResiduals();
  kept = 0;
  for (int i = 0; i < n; ++i) {
    if (keep[static_cast<size_t>(i)]) scratch[static_cast<size_t>(kept++)] = residuals[static_cast<size_t>(i)];
  }
  const double lower_limit = median(kept);
  for (int i = 0; i < n; ++i) {
    lower[static_cast<size_t>(i)] =
        keep[static_cast<size_t>(i)] && residuals[static_cast<size_t>(i)] <= lower_limit;
  }
  Line envelope_line = line;
  if (fitLine(points, n, lower, envelope_line)) line = envelope_line;

  // Then lowered onto the lowest kept minimum, so that the line follows the envelope (delay ≈ 0)
  // rather than the average minimum delay.
  computeResiduals();
  double lowest = 0.0;
  bool first = true;
  for (int i = 0; i < n; ++i) {
    if (!keep[static_cast<size_t>(i)]) continue;
    if (first || residuals[static_cast<size_t>(i)] < lowest) lowest = residuals[static_cast<size_t>(i)];
    first = false;
  }
  x_centre_ = line.centre;
  offset_ = line.value_at_centre + lowest;
  drift_ = line.slope;
  fitted_segments_ = kept;
}

TimeNs ClockMapper::toHost(std::int64_t device_t_ns) const noexcept {
  if (!started_) return device_t_ns;
  const std::int64_t dx = device_t_ns - device_ref_;
  const double y = envelope(static_cast<double>(dx));
  return arrival_ref_ + dx + static_cast<std::int64_t>(std::llround(y)) - options_.min_latency_ns;
}

}  // namespace fingertrack
