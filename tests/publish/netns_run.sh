#!/bin/sh
# Runs a command in a fresh private network namespace whose loopback carries multicast, so that
# LCM's udpm traffic of a test stays inside it and parallel tests cannot hear each other.
#   tests/publish/netns_run.sh CMD [ARGS...]
# Inside, FT_NETNS=1 is set (tests use it to know they are in the namespace). Needs root (or
# CAP_SYS_ADMIN) and iproute2; fails loudly when it cannot set the namespace up. The namespace
# disappears with the last process in it.
set -eu
if [ "$#" -eq 0 ]; then
  echo "usage: netns_run.sh CMD [ARGS...]" >&2
  exit 2
fi
if [ "${FT_NETNS_SETUP:-}" != 1 ]; then
  FT_NETNS_SETUP=1 exec unshare --net -- /bin/sh "$0" "$@" || {
    echo "netns_run.sh: unshare --net failed (root or CAP_SYS_ADMIN needed)" >&2
    exit 1
  }
fi
unset FT_NETNS_SETUP
if ! ip link set lo up multicast on || ! ip route add 239.0.0.0/8 dev lo; then
  echo "netns_run.sh: cannot enable multicast on the namespace's loopback" >&2
  exit 1
fi
export FT_NETNS=1
exec "$@"
