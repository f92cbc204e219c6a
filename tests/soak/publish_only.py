#!/usr/bin/env python3
"""fingertrackd is publish-only on LCM with ttl=0 by default (issue 8, hardening). In a private
network namespace, the daemon on the sim source with its default configuration:
  - logs that it publishes to the default URL, udpm://239.255.76.67:7667?ttl=0;
  - holds one UDP socket (its /proc/PID/fd socket inodes matched against /proc/PID/net/udp and
    udp6), liblcm's send socket, on an ephemeral port, with nothing queued to it: no receive
    socket on the LCM port or group. liblcm joins the group on that send socket, so the
    namespace's /proc/net/igmp counts one member while the daemon is alone;
  - its packets arrive with IP TTL 0 (IP_RECVTTL on a listener in the namespace: the socket
    option itself cannot be read from outside the process, the TTL of what it sends can);
and the same holds after a listener has joined the group and received its messages.
    publish_only.py --daemon FINGERTRACKD
"""
import argparse
import os
import shutil
import socket
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import udpm_netns  # noqa: E402
from udpm_netns import fail  # noqa: E402

DEFAULT_URL = "udpm://239.255.76.67:7667?ttl=0"


def socket_inodes(pid):
    inodes = set()
    for fd in os.listdir("/proc/%d/fd" % pid):
        try:
            target = os.readlink("/proc/%d/fd/%s" % (pid, fd))
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:["):-1])
    return inodes


def udp_sockets(pid):
    """(table, local address hex, local port, rx_queue, drops, inode) of the process's UDP sockets."""
    inodes = socket_inodes(pid)
    found = []
    for table in ("udp", "udp6"):
        with open("/proc/%d/net/%s" % (pid, table)) as f:
            next(f)
            for line in f:
                fields = line.split()
                address, port = fields[1].split(":")
                rx_queue = int(fields[4].split(":")[1], 16)
                if fields[9] in inodes:
                    found.append((table, address, int(port, 16), rx_queue, int(fields[12]), fields[9]))
    return found


def group_members():
    """Users of the LCM group in this namespace (/proc/net/igmp lists groups as host-order hex)."""
    packed = socket.inet_aton(udpm_netns.GROUP)
    forms = {packed.hex().upper(), packed[::-1].hex().upper()}
    with open("/proc/net/igmp") as f:
        for line in f:
            fields = line.split()
            if fields and fields[0].upper() in forms:
                return int(fields[1])
    return 0


def check_sockets(pid, when, expected_members):
    """The daemon holds one UDP socket, liblcm's send socket: on an ephemeral port, never the LCM
    port, nothing queued to it or dropped by it. liblcm's udpm provider also joins the group on that
    socket (lcm_udpm_create); a membership is not a receive socket, since the kernel delivers the
    group's datagrams by port and that socket's port is not 7667."""
    sockets = udp_sockets(pid)
    if len(sockets) != 1:
        fail("%s: the daemon holds %d UDP sockets, expected liblcm's send socket only: %s" % (when, len(sockets), sockets))
    table, address, port, rx_queue, drops, inode = sockets[0]
    if port == udpm_netns.PORT or address.upper() in {socket.inet_aton(udpm_netns.GROUP).hex().upper(),
                                                      socket.inet_aton(udpm_netns.GROUP)[::-1].hex().upper()}:
        fail("%s: the daemon's socket is bound to the LCM port or group: %s:%d" % (when, address, port))
    if rx_queue != 0 or drops != 0:
        fail("%s: %d bytes are queued to the daemon's send socket, %d dropped: it receives" % (when, rx_queue, drops))
    members = group_members()
    if members != expected_members:
        fail("%s: the LCM group has %d members in the namespace, expected %d" % (when, members, expected_members))
    print("%s: the daemon's one UDP socket %s port %d (rx queue %d, drops %d); group members %d"
          % (when, table, port, rx_queue, drops, members))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--daemon", required=True)
    args = parser.parse_args()
    udpm_netns.enter_private_netns()
    work = tempfile.mkdtemp(prefix="ft_publish_only_")
    log_path = os.path.join(work, "daemon.log")
    daemon = udpm_netns.start_daemon(args.daemon, ["--seconds", "30"], log_path)
    try:
        # A hang guard, not a timing assertion: the daemon logs its URL before it runs.
        for _ in range(300):
            with open(log_path) as f:
                log = f.read()
            if "publishing to" in log or daemon.poll() is not None:
                break
            time.sleep(0.1)
        if daemon.poll() is not None:
            fail("fingertrackd exited with %d:\n%s" % (daemon.returncode, log))
        if "publishing to " + DEFAULT_URL not in log:
            fail("the daemon does not say it publishes to %s:\n%s" % (DEFAULT_URL, log))
        # Its first status has gone out by now (status at start and at 1 Hz): the send socket exists.
        time.sleep(1.5)
        check_sockets(daemon.pid, "alone", expected_members=1)

        sock = udpm_netns.listen(timeout_s=5.0, receive_ttl=True)
        ttls, channels = [], set()
        while len(ttls) < 50:
            message = udpm_netns.receive(sock)
            if message is None:
                fail("no LCM message from the daemon within 5 s (received %d)" % len(ttls))
            channels.add(message[0])
            ttls.append(message[2])
        if any(ttl != 0 for ttl in ttls):
            fail("packets arrived with TTL %s, expected 0" % sorted(set(ttls), key=str))
        print("received %d packets on %s, every one with TTL 0" % (len(ttls), sorted(channels)))
        check_sockets(daemon.pid, "with a listener", expected_members=2)
    finally:
        udpm_netns.stop(daemon)
        shutil.rmtree(work, ignore_errors=True)
    print("publish_only: passed")


if __name__ == "__main__":
    main()
