#pragma once
// The last `capacity` samples of a per-frame measurement (latency, processing time) and their
// percentiles. add() runs per frame and allocates nothing; percentile() sorts a copy into
// scratch kept from construction, so it is meant for status reports, about once a second.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace fingertrack {

class SampleWindow {
 public:
  explicit SampleWindow(std::size_t capacity)
      : values_(std::max<std::size_t>(capacity, 1)), scratch_(values_.size()) {}

  void add(double value) noexcept {
    values_[next_] = value;
    next_ = (next_ + 1) % values_.size();
    count_ = std::min(count_ + 1, values_.size());
  }

  /// The sample of rank floor(q · n) among the kept ones (as evaluation's percentiles() takes
  /// it); 0 before any sample.
  double percentile(double q) const {
    if (count_ == 0) return 0.0;
    std::copy_n(values_.begin(), count_, scratch_.begin());
    const std::size_t k =
        std::min(count_ - 1, static_cast<std::size_t>(std::floor(q * static_cast<double>(count_))));
    const auto end = scratch_.begin() + static_cast<std::ptrdiff_t>(count_);
    std::nth_element(scratch_.begin(), scratch_.begin() + static_cast<std::ptrdiff_t>(k), end);
    return scratch_[k];
  }

  std::size_t count() const noexcept { return count_; }

 private:
  std::vector<double> values_;
  mutable std::vector<double> scratch_;
  std::size_t next_ = 0;
  std::size_t count_ = 0;
};

}  // namespace fingertrack
