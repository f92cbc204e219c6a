// fingertrackd's configuration loader on arbitrary bytes: a refusal is an InputError, never a
// crash, a hang or a configuration that fails its own validation.
#include <cstdlib>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/daemon/config.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const fingertrack::DaemonConfig config =
        fingertrack::loadDaemonConfig(fingertrack::fuzz::writeInput(data, size, "fingertrackd.yaml"));
    if (!config.validate().empty()) std::abort();
  } catch (const fingertrack::InputError&) {
  }
  return 0;
}
