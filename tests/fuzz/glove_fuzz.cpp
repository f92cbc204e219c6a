// The glove loader on arbitrary bytes: an accepted glove passes its own validation.
#include <cstdlib>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/model/glove.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const fingertrack::GloveModel glove =
        fingertrack::loadGlove(fingertrack::fuzz::writeInput(data, size, "glove.yaml"));
    if (!glove.validate().empty()) std::abort();
  } catch (const fingertrack::InputError&) {
  }
  return 0;
}
