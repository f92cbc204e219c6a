#include "fingertrack/core/validation.hpp"

#include <algorithm>

#include <cmath>
#include <cstdio>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack {

std::string formatValue(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.10g", value);
  return buffer;
}

std::string joinWithCommas(const std::vector<std::string>& words) {
  std::string joined;
  for (const std::string& word : words) joined += (joined.empty() ? "" : ", ") + word;
  return joined;
}

Checks& Checks::oneOf(std::string_view key, const std::string& value, const std::vector<std::string>& allowed) {
  return require(std::find(allowed.begin(), allowed.end(), value) != allowed.end(), key, value,
                 "must be one of " + joinWithCommas(allowed));
}

Checks& Checks::require(bool ok, std::string_view key, std::string value, std::string_view rule) {
  if (!ok) violations_.push_back({std::string(key), std::move(value), std::string(rule)});
  return *this;
}

Checks& Checks::finite(std::string_view key, double value) {
  return require(std::isfinite(value), key, formatValue(value), "must be a finite number");
}

Checks& Checks::positive(std::string_view key, double value) {
  return require(std::isfinite(value) && value > 0.0, key, formatValue(value),
                 "must be a finite number > 0");
}

Checks& Checks::nonNegative(std::string_view key, double value) {
  return require(std::isfinite(value) && value >= 0.0, key, formatValue(value),
                 "must be a finite number >= 0");
}

Checks& Checks::atLeast(std::string_view key, double value, double minimum) {
  return require(std::isfinite(value) && value >= minimum, key, formatValue(value),
                 "must be >= " + formatValue(minimum));
}

Checks& Checks::inRange(std::string_view key, double value, double lo, double hi) {
  return require(std::isfinite(value) && value >= lo && value <= hi, key, formatValue(value),
                 "must be in [" + formatValue(lo) + ", " + formatValue(hi) + "]");
}

void throwIfInvalid(const std::string& file, const Violations& violations,
                    const std::string& key_prefix) {
  if (violations.empty()) return;
  const Violation& first = violations.front();
  throw InputError(file, key_prefix + first.key, first.value, first.rule);
}

void appendPrefixed(Violations& all, Violations part, const std::string& prefix) {
  for (Violation& v : part) {
    v.key = prefix + v.key;
    all.push_back(std::move(v));
  }
}

}  // namespace fingertrack
