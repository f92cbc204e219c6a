#include "fingertrack/capture/frame_source.hpp"

namespace fingertrack {

const char* toString(GrabStatus status) {
  switch (status) {
    case GrabStatus::kFrame: return "frame";
    case GrabStatus::kTimeout: return "timeout";
    case GrabStatus::kEndOfData: return "end of data";
    case GrabStatus::kDeviceLost: return "device lost";
  }
  return "unknown";
}

}  // namespace fingertrack
