// One-off converter: the reference calibration's cameras 0 and 1 → the project's stereo
// calibration file, tests/data/lowcostmocap_ir_3cam_singlemarker/calibration_cam01.yaml.
// Run: lowcostmocap_convert_calibration [output.yaml]
#include <cstdio>
#include <exception>

#include "lowcostmocap_reference.hpp"

int main(int argc, char** argv) {
  using namespace fingertrack;
  try {
    const std::string dir = realdata::lowCostMocapDir();
    const std::string out = argc > 1 ? argv[1] : dir + "/calibration_cam01.yaml";
    saveStereoCalibration(out, realdata::referenceRig(dir, 0, 1));
    std::printf("wrote %s\n", out.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
}
