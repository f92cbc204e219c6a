// Recorded blobs messages (what `blobs:FILE` replays) on arbitrary bytes, checked as
// RecordedBlobsLog checks every event before decoding it: a message is refused (InputError) or
// goes through the tracker like a recorded frame, and whatever the blobs claim (NaN centroids,
// absurd boxes, more cameras than the rig has) every output stays finite. A message the check
// passes always decodes, and never into more entries than its bytes hold.
#include <cstdlib>
#include <vector>

#include "fingertrack/core/input_error.hpp"
#include "fingertrack/pipeline/tracker.hpp"
#include "fingertrack/publish/messages.hpp"
#include "fingertrack/publish/recorded_blobs.hpp"
#include "fingertrack/sim/sim_rig.hpp"

namespace {

bool finite(const fingertrack::FilterOutput& out) {
  bool ok = out.tip.matrix().allFinite() && out.velocity.allFinite() && out.angular_velocity.allFinite() &&
            out.predicted_tip.matrix().allFinite() && out.tip_position_covariance.allFinite() &&
            out.orientation_covariance.allFinite();
  for (const fingertrack::Vec3& marker : out.markers) ok = ok && marker.allFinite();
  return ok;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const fingertrack::Rig rig = fingertrack::sim::makeRig();
  static fingertrack::blobs_t message;
  static std::vector<std::vector<fingertrack::Blob>> per_camera;
  fingertrack::Tracker tracker(rig, fingertrack::GloveModel{});
  // The same bytes three frames in a row: the first full chain starts the filter, the next
  // frames update it.
  try {
    fingertrack::checkBlobsEncoding({data, size}, "fuzz input", 0);
  } catch (const fingertrack::InputError&) {
    return 0;
  }
  if (message.decode(data, 0, static_cast<int>(size)) < 0) std::abort();
  fingertrack::fromBlobs(message, per_camera);
  if (per_camera.size() != message.cameras.size()) std::abort();
  for (int frame = 0; frame < 3; ++frame) {
    const fingertrack::TrackStep& step = tracker.processBlobs(frame * 8'333'333LL, per_camera);
    if (!finite(step.filter)) std::abort();
  }
  return 0;
}
