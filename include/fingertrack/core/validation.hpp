#pragma once
// Options structs validate themselves: validate() returns every violated rule, each naming the
// key, the value and the rule, so a loader can report the first one with the file it came from.
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace fingertrack {

struct Violation {
  std::string key;
  std::string value;
  std::string rule;
};

using Violations = std::vector<Violation>;

/// Formats a number the way error messages and effective-config dumps show it.
std::string formatValue(double value);

/// "a, b, c": the allowed words of a "must be one of" rule.
std::string joinWithCommas(const std::vector<std::string>& words);

/// Collects violations with short, uniform rule texts.
class Checks {
 public:
  Checks& require(bool ok, std::string_view key, std::string value, std::string_view rule);
  Checks& finite(std::string_view key, double value);
  Checks& positive(std::string_view key, double value);
  Checks& nonNegative(std::string_view key, double value);
  Checks& atLeast(std::string_view key, double value, double minimum);
  Checks& inRange(std::string_view key, double value, double lo, double hi);
  Checks& oneOf(std::string_view key, const std::string& value, const std::vector<std::string>& allowed);

  const Violations& violations() const { return violations_; }
  Violations take() { return std::move(violations_); }

 private:
  Violations violations_;
};

/// Appends `part` to `all` with `prefix` before each key (options nested in options).
void appendPrefixed(Violations& all, Violations part, const std::string& prefix);

/// Throws InputError(file, ...) for the first violation, if any.
void throwIfInvalid(const std::string& file, const Violations& violations,
                    const std::string& key_prefix = {});

}  // namespace fingertrack
