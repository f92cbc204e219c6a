// fingertrack-calibrate's points CSV reader on arbitrary bytes: accepted samples are finite.
#include <cmath>
#include <cstdlib>

#include "fingertrack/calibration/points_file.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    for (const fingertrack::calibration::PointSample& sample :
         fingertrack::calibration::readPointsFile(fingertrack::fuzz::writeInput(data, size, "points.csv"))) {
      for (const auto& pixel : sample.pixel)
        if (!pixel.allFinite()) std::abort();
    }
  } catch (const fingertrack::InputError&) {
  }
  return 0;
}
