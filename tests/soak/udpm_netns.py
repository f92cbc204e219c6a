"""Shared by the soak and publish-only tests: a private network namespace whose loopback carries
LCM's multicast, fingertrackd started in it, and a plain UDP multicast listener that reads LCM's
small-message packets (no LCM library: what arrives on the wire is what is checked).

LCM packet (one datagram, messages under ~64 kB): uint32 magic 0x4c433032 "LC02", uint32 sequence
number, the channel NUL-terminated, then the encoded message. All big-endian.
"""
import os
import socket
import struct
import subprocess
import sys

GROUP = "239.255.76.67"
PORT = 7667
SHORT_MAGIC = 0x4C433032
# Linux's <netinet/in.h> values; Python's socket module does not name IP_RECVTTL.
IP_RECVTTL = getattr(socket, "IP_RECVTTL", 12)
IP_TTL = getattr(socket, "IP_TTL", 2)


def fail(message):
    print("FAILED: " + message, file=sys.stderr)
    sys.exit(1)


def enter_private_netns():
    """Re-executes this script under `unshare --net` once, then brings up multicast on lo with its
    own route to 239.0.0.0/8. Fails loudly (never skips) when the namespace cannot be made."""
    if os.environ.get("FT_SOAK_NETNS") != "1":
        env = dict(os.environ, FT_SOAK_NETNS="1")
        try:
            os.execvpe("unshare", ["unshare", "--net", "--", sys.executable] + sys.argv, env)
        except OSError as error:
            fail("unshare --net: %s (root or CAP_SYS_ADMIN needed)" % error)
    for command in (["ip", "link", "set", "lo", "up", "multicast", "on"],
                    ["ip", "route", "add", "239.0.0.0/8", "dev", "lo"]):
        if subprocess.run(command).returncode != 0:
            fail("cannot set up the private namespace: " + " ".join(command))


def listen(timeout_s=1.0, receive_ttl=False):
    """A socket that has joined the LCM group on lo (in the private namespace)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    sock.bind(("", PORT))
    membership = struct.pack("4s4s", socket.inet_aton(GROUP), socket.inet_aton("127.0.0.1"))
    sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, membership)
    if receive_ttl:
        sock.setsockopt(socket.IPPROTO_IP, IP_RECVTTL, 1)
    sock.settimeout(timeout_s)
    return sock


def parse_packet(packet):
    """(channel, data) of a small LCM message, or None for anything else (fragments)."""
    if len(packet) < 8 or struct.unpack(">I", packet[:4])[0] != SHORT_MAGIC:
        return None
    end = packet.find(b"\0", 8)
    if end < 0:
        return None
    return packet[8:end].decode("ascii", "replace"), packet[end + 1:]


def receive(sock):
    """(channel, data, ttl or None), or None on timeout. ttl needs listen(receive_ttl=True)."""
    try:
        packet, ancillary, _, _ = sock.recvmsg(65536, socket.CMSG_SPACE(4))
    except socket.timeout:
        return None
    ttl = None
    for level, kind, value in ancillary:
        if level == socket.IPPROTO_IP and kind == IP_TTL:
            ttl = struct.unpack("i", value[:4])[0]
    message = parse_packet(packet)
    return None if message is None else (message[0], message[1], ttl)


def start_daemon(daemon, args, log_path):
    log = open(log_path, "w")
    return subprocess.Popen([daemon, "--quiet"] + args, stdout=log, stderr=subprocess.STDOUT)


def stop(process):
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def status_field(line, name):
    """The value of one '/proc/PID/status' line such as 'VmRSS:  1234 kB', in kB."""
    return int(line[len(name) + 1:].split()[0])


def rss_kib(pid):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return status_field(line, "VmRSS")
    fail("no VmRSS for process %d" % pid)
