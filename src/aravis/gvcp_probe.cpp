#include "fingertrack/aravis/gvcp_probe.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>

#include "fingertrack/capture/frame_source.hpp"

namespace fingertrack {

namespace {

constexpr std::uint8_t kCommandKey = 0x42;
constexpr std::uint8_t kFlagAcknowledge = 0x01;
constexpr std::uint16_t kReadRegisterCommand = 0x0080;
constexpr std::uint16_t kReadRegisterAck = 0x0081;
constexpr std::size_t kHeaderBytes = 8;

std::uint16_t be16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>((p[0] << 8) | p[1]);
}

std::uint32_t be32(const std::uint8_t* p) noexcept {
  return (static_cast<std::uint32_t>(p[0]) << 24) | (static_cast<std::uint32_t>(p[1]) << 16) |
         (static_cast<std::uint32_t>(p[2]) << 8) | p[3];
}

void putBe16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v >> 8);
  p[1] = static_cast<std::uint8_t>(v);
}

void putBe32(std::uint8_t* p, std::uint32_t v) noexcept {
  putBe16(p, static_cast<std::uint16_t>(v >> 16));
  putBe16(p + 2, static_cast<std::uint16_t>(v));
}

}  // namespace

std::array<std::uint8_t, 12> encodeGvcpReadRegister(std::uint16_t request_id, std::uint32_t address) noexcept {
  std::array<std::uint8_t, 12> packet{};
  packet[0] = kCommandKey;
  packet[1] = kFlagAcknowledge;
  putBe16(&packet[2], kReadRegisterCommand);
  putBe16(&packet[4], 4);
  putBe16(&packet[6], request_id);
  putBe32(&packet[8], address);
  return packet;
}

GvcpReadAck decodeGvcpReadRegisterAck(const std::uint8_t* data, std::size_t size,
                                      std::uint16_t request_id) noexcept {
  GvcpReadAck ack;
  if (size < kHeaderBytes || be16(data + 2) != kReadRegisterAck || be16(data + 6) != request_id) return ack;
  ack.answered = true;
  if (be16(data) == 0 && size >= kHeaderBytes + 4 && be16(data + 4) >= 4) ack.value = be32(data + kHeaderBytes);
  return ack;
}

bool GvcpProbe::open(std::uint32_t interface_ipv4, std::uint32_t camera_ipv4, std::uint16_t port) noexcept {
  close();
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  sockaddr_in local{};
  local.sin_family = AF_INET;
  local.sin_addr.s_addr = htonl(interface_ipv4);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&local), sizeof local) != 0) {
    ::close(fd);
    return false;
  }
  socket_ = fd;
  camera_ipv4_ = camera_ipv4;
  port_ = port;
  return true;
}

void GvcpProbe::close() noexcept {
  if (socket_ >= 0) ::close(socket_);
  socket_ = -1;
}

GvcpProbe::Answer GvcpProbe::askControl(TimeNs timeout_ns, int attempts) noexcept {
  if (socket_ < 0) return Answer::kNoAnswer;
  sockaddr_in camera{};
  camera.sin_family = AF_INET;
  camera.sin_port = htons(port_);
  camera.sin_addr.s_addr = htonl(camera_ipv4_);
  for (int attempt = 0; attempt < attempts; ++attempt) {
    // GigE Vision reserves request id 0.
    request_id_ = static_cast<std::uint16_t>(request_id_ == 0xffff ? 1 : request_id_ + 1);
    const auto command = encodeGvcpReadRegister(request_id_, kGvcpControlPrivilegeRegister);
    if (::sendto(socket_, command.data(), command.size(), MSG_NOSIGNAL, reinterpret_cast<const sockaddr*>(&camera),
                 sizeof camera) != static_cast<ssize_t>(command.size()))
      continue;
    const TimeNs deadline_ns = monotonicNowNs() + timeout_ns;
    for (TimeNs left_ns = timeout_ns; left_ns > 0; left_ns = deadline_ns - monotonicNowNs()) {
      pollfd ready{socket_, POLLIN, 0};
      if (::poll(&ready, 1, static_cast<int>(std::max<TimeNs>(left_ns / 1'000'000, 1))) <= 0) continue;
      std::array<std::uint8_t, 64> answer{};
      sockaddr_in from{};
      socklen_t from_size = sizeof from;
      const ssize_t got = ::recvfrom(socket_, answer.data(), answer.size(), MSG_DONTWAIT,
                                     reinterpret_cast<sockaddr*>(&from), &from_size);
      if (got <= 0 || from.sin_addr.s_addr != camera.sin_addr.s_addr) continue;
      const GvcpReadAck ack = decodeGvcpReadRegisterAck(answer.data(), static_cast<std::size_t>(got), request_id_);
      if (!ack.answered) continue;
      if (ack.value && (*ack.value & kGvcpControlPrivilegeHeld) == 0) return Answer::kNotControlled;
      return Answer::kControlled;
    }
  }
  return Answer::kNoAnswer;
}

}  // namespace fingertrack
