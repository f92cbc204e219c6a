#pragma once
// Asks a GigE Vision camera, on a GVCP socket of its own, whether it is still there and still
// controlled: one READREG of the control channel privilege register (CCP, 0x0a00). GigE Vision
// lets any application read a camera's registers; only writes need the control privilege, so
// this second client does not disturb Aravis's control channel. Why: Aravis 0.8 notices a
// vanished camera only through its heartbeat thread (a read every 1 s, retried for 5 s, both
// compile-time constants), ~6 s after the camera went; AravisCameraStream asks this probe once
// the stream has been silent for AravisOptions::probe_after_ms (docs/aravis.md, "Loss").
#include <array>
#include <cstdint>
#include <optional>

#include "fingertrack/core/types.hpp"

namespace fingertrack {

inline constexpr std::uint16_t kGvcpPort = 3956;
inline constexpr std::uint32_t kGvcpControlPrivilegeRegister = 0x0a00;
/// CCP bits: exclusive access (bit 31 in the spec's numbering, value 1) and control access (2).
inline constexpr std::uint32_t kGvcpControlPrivilegeHeld = 0x1 | 0x2;

/// A READREG_CMD for one register, acknowledgement requested, big-endian as on the wire.
std::array<std::uint8_t, 12> encodeGvcpReadRegister(std::uint16_t request_id, std::uint32_t address) noexcept;

/// What an acknowledgement says. `answered`: a READREG_ACK for `request_id` (any status: the
/// camera is there); `value`: the register, when the status is success.
struct GvcpReadAck {
  bool answered = false;
  std::optional<std::uint32_t> value;
};
GvcpReadAck decodeGvcpReadRegisterAck(const std::uint8_t* data, std::size_t size,
                                      std::uint16_t request_id) noexcept;

class GvcpProbe {
 public:
  enum class Answer {
    kControlled,     ///< answered, and the CCP shows a controller
    kNotControlled,  ///< answered, nobody holds control: the camera restarted or was released
    kNoAnswer,       ///< nothing within attempts × timeout (or the probe is not open)
  };

  GvcpProbe() = default;
  ~GvcpProbe() { close(); }
  GvcpProbe(const GvcpProbe&) = delete;
  GvcpProbe& operator=(const GvcpProbe&) = delete;

  /// A UDP socket bound to `interface_ipv4` (host byte order, the interface Aravis reaches the
  /// camera through; 0 = any) for the camera at `camera_ipv4`:`port`. False if no socket.
  bool open(std::uint32_t interface_ipv4, std::uint32_t camera_ipv4, std::uint16_t port = kGvcpPort) noexcept;
  void close() noexcept;
  bool isOpen() const noexcept { return socket_ >= 0; }

  /// Reads the CCP: up to `attempts` commands, each waiting `timeout_ns` for its answer. An
  /// answer from any other address, or to another request, is ignored. Blocks at most
  /// attempts × timeout.
  Answer askControl(TimeNs timeout_ns, int attempts) noexcept;

 private:
  int socket_ = -1;
  std::uint32_t camera_ipv4_ = 0;
  std::uint16_t port_ = kGvcpPort;
  std::uint16_t request_id_ = 0;
};

}  // namespace fingertrack
