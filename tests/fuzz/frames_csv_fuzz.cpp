// A replay directory's frames.csv on arbitrary bytes: an accepted listing has strictly
// increasing times; anything else is an InputError.
#include <cstdlib>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/sources/replay_source.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  fingertrack::fuzz::writeInput(data, size, "frames.csv");
  try {
    const fingertrack::ReplaySource source(fingertrack::fuzz::inputDirectory().string());
    if (source.frameCount() == 0) std::abort();
  } catch (const fingertrack::InputError&) {
  }
  return 0;
}
