#pragma once
// Bad input (a file, a key, a command-line value) is reported as one line naming the file, the
// key, the offending value and the rule it breaks; tools print it and exit with code 2.
#include <stdexcept>
#include <string>

namespace fingertrack {

class InputError : public std::runtime_error {
 public:
  InputError(std::string file, std::string key, std::string value, std::string rule);

  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }
  const std::string& value() const { return value_; }
  const std::string& rule() const { return rule_; }

 private:
  std::string file_, key_, value_, rule_;
};

/// Exit code of every tool for bad input.
inline constexpr int kExitBadInput = 2;

}  // namespace fingertrack
