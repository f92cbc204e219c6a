#include "fingertrack/core/input_error.hpp"

namespace fingertrack {
namespace {

std::string describe(const std::string& file, const std::string& key, const std::string& value,
                     const std::string& rule) {
  std::string message = file.empty() ? std::string("input") : file;
  if (!key.empty()) message += ": " + key;
  if (!value.empty()) message += " = " + value;
  message += ": " + rule;
  return message;
}

}  // namespace

InputError::InputError(std::string file, std::string key, std::string value, std::string rule)
    : std::runtime_error(describe(file, key, value, rule)),
      file_(std::move(file)),
      key_(std::move(key)),
      value_(std::move(value)),
      rule_(std::move(rule)) {}

}  // namespace fingertrack
