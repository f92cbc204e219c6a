#pragma once
// A private network namespace for runs that publish over LCM udpm but must neither depend on the
// host's multicast route nor be heard by (or hear) other runs: the benchmark, and tests.
// The same set-up as tests/publish/netns_run.sh (`unshare -n`; `ip link set lo up multicast on`;
// `ip route add 239.0.0.0/8 dev lo`), done in-process with unshare(2) and two ioctls, so no
// re-execution and no iproute2 are needed.

namespace fingertrack {

/// Moves the calling thread into a new network namespace whose loopback is up, carries
/// multicast and routes 239.0.0.0/8; threads and processes it starts afterwards are in it too,
/// threads started before are not, so call it before starting any. Throws std::system_error
/// naming the failing step (unshare needs root or CAP_SYS_ADMIN).
void enterPrivateNetworkNamespace();

}  // namespace fingertrack
