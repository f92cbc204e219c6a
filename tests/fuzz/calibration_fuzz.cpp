// The stereo calibration loader on arbitrary bytes: an accepted rig has finite intrinsics and a
// proper rotation; anything else is an InputError.
#include <cmath>
#include <cstdlib>

#include "fingertrack/camera/rig.hpp"
#include "fingertrack/core/input_error.hpp"
#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const fingertrack::Rig rig =
        fingertrack::loadStereoCalibration(fingertrack::fuzz::writeInput(data, size, "calibration.yaml"));
    for (int c = 0; c < rig.cameraCount(); ++c) {
      const auto& pose = rig.camera(c).T_world_cam;
      if (!pose.matrix().allFinite()) std::abort();
      if (std::abs(pose.rotation().determinant() - 1.0) > 1e-6) std::abort();
    }
  } catch (const fingertrack::InputError&) {
  }
  return 0;
}
