#include "fingertrack/calibration/points_file.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string_view>

#include "fingertrack/core/input_error.hpp"

namespace fingertrack::calibration {
namespace {

template <typename Number>
bool parseWhole(std::string_view text, Number& out) {
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), out);
  return ec == std::errc() && end == text.data() + text.size();
}

std::vector<std::string_view> splitFields(std::string_view line) {
  std::vector<std::string_view> fields;
  size_t start = 0;
  for (;;) {
    const size_t comma = line.find(',', start);
    fields.push_back(line.substr(start, comma == std::string_view::npos ? comma : comma - start));
    if (comma == std::string_view::npos) return fields;
    start = comma + 1;
  }
}

}  // namespace

std::vector<PointSample> readPointsFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "", "cannot be opened");
  std::vector<PointSample> samples;
  std::string line;
  int line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string key = "line " + std::to_string(line_number);
    if (line_number == 1) {
      if (line != kPointsHeader)
        throw InputError(path, key, line, std::string("header must be ") + kPointsHeader);
      continue;
    }
    if (line.empty()) continue;
    const auto fields = splitFields(line);
    if (fields.size() != 5) throw InputError(path, key, line, "must have 5 comma-separated fields");
    PointSample sample;
    if (!parseWhole(fields[0], sample.t_ns))
      throw InputError(path, key, line, "t_ns must be an integer (nanoseconds)");
    for (int i = 0; i < 4; ++i) {
      double value = 0.0;
      if (!parseWhole(fields[static_cast<size_t>(i + 1)], value) || !std::isfinite(value))
        throw InputError(path, key, line, "pixel coordinates must be finite numbers");
      sample.pixel[static_cast<size_t>(i / 2)][i % 2] = value;
    }
    samples.push_back(sample);
  }
  if (line_number == 0) throw InputError(path, "line 1", "", std::string("header must be ") + kPointsHeader);
  return samples;
}

void writePointsFile(const std::string& path, std::span<const PointSample> samples) {
  std::FILE* file = std::fopen(path.c_str(), "w");
  if (!file) throw InputError(path, "", "", "cannot be written");
  std::fprintf(file, "%s\n", kPointsHeader);
  for (const PointSample& s : samples)
    std::fprintf(file, "%lld,%.6f,%.6f,%.6f,%.6f\n", static_cast<long long>(s.t_ns), s.pixel[0].x(),
                 s.pixel[0].y(), s.pixel[1].x(), s.pixel[1].y());
  const bool ok = std::ferror(file) == 0;
  if (std::fclose(file) != 0 || !ok) throw InputError(path, "", "", "cannot be written");
}

}  // namespace fingertrack::calibration
