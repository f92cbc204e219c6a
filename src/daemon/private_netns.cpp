#include "fingertrack/daemon/private_netns.hpp"

#include <arpa/inet.h>
#include <net/if.h>
#include <net/route.h>
#include <netinet/in.h>
#include <sched.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <system_error>

namespace fingertrack {
namespace {

[[noreturn]] void fail(const char* step) {
  throw std::system_error(errno, std::generic_category(), step);
}

void setIpv4(sockaddr& address, const char* dotted) {
  sockaddr_in ipv4{};
  ipv4.sin_family = AF_INET;
  inet_pton(AF_INET, dotted, &ipv4.sin_addr);
  std::memcpy(&address, &ipv4, sizeof ipv4);
}

}  // namespace

void enterPrivateNetworkNamespace() {
  if (unshare(CLONE_NEWNET) != 0) fail("unshare(CLONE_NEWNET) (root or CAP_SYS_ADMIN needed)");
  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) fail("socket(AF_INET) in the new network namespace");
  struct Closer {
    int fd;
    ~Closer() { close(fd); }
  } closer{fd};

  ifreq loopback{};
  std::strncpy(loopback.ifr_name, "lo", IFNAMSIZ - 1);
  if (ioctl(fd, SIOCGIFFLAGS, &loopback) != 0) fail("SIOCGIFFLAGS lo");
  loopback.ifr_flags = static_cast<short>(loopback.ifr_flags | IFF_UP | IFF_MULTICAST);
  if (ioctl(fd, SIOCSIFFLAGS, &loopback) != 0) fail("ip link set lo up multicast on");

  rtentry route{};
  setIpv4(route.rt_dst, "239.0.0.0");
  setIpv4(route.rt_genmask, "255.0.0.0");
  setIpv4(route.rt_gateway, "0.0.0.0");
  route.rt_flags = RTF_UP;
  char device[] = "lo";
  route.rt_dev = device;
  if (ioctl(fd, SIOCADDRT, &route) != 0) fail("ip route add 239.0.0.0/8 dev lo");
}

}  // namespace fingertrack
