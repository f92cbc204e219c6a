"""A Python subscriber (the lcm package from PyPI, the generated Python types) receives every
pose LcmPublisher sends, in order, bit-identical. Run inside a private network namespace:
  netns_run.sh PYENV/bin/python python_subscriber_test.py TYPES_DIR PUBLISHER TMPDIR
"""
import os
import subprocess
import sys

import lcm

sys.path.insert(0, sys.argv[1])
from fingertrack import pose_t  # noqa: E402

URL = "udpm://239.255.76.67:7667?ttl=0"
# The same group with a receive buffer for a whole burst (the kernel default holds fewer than a
# hundred packets).
SUBSCRIBER_URL = URL + "&recv_buf_size=4194304"
COUNT = 200


def read_expected(path):
    messages = []
    with open(path, "rb") as f:
        data = f.read()
    offset = 0
    while offset < len(data):
        n = int.from_bytes(data[offset:offset + 4], "big")
        messages.append(data[offset + 4:offset + 4 + n])
        offset += 4 + n
    return messages


def main():
    publisher, tmpdir = sys.argv[2], sys.argv[3]
    if os.environ.get("FT_NETNS") != "1":
        print("FAILED: not inside netns_run.sh")
        return 1
    expected_path = os.path.join(tmpdir, "python_subscriber_%d.bin" % os.getpid())
    received = []
    lc = lcm.LCM(SUBSCRIBER_URL)
    subscription = lc.subscribe("FINGERTRACK_POSE", lambda channel, data: received.append(data))
    # LCM drops beyond 30 queued messages by default; this reads only after the publisher ran.
    subscription.set_queue_capacity(0)
    child = subprocess.Popen([publisher, str(COUNT), expected_path, URL])
    # Read while the publisher runs (LCM's receive buffer holds a burst only so long). A hang
    # guard, not a timing assertion: stop after 5 s without a message.
    while len(received) < COUNT and lc.handle_timeout(5000) > 0:
        pass
    returncode = child.wait()
    expected = read_expected(expected_path)
    os.remove(expected_path)

    failures = []
    if returncode != 0:
        failures.append("publisher exited with %d" % returncode)
    if len(expected) != COUNT:
        failures.append("publisher wrote %d messages" % len(expected))
    if len(received) != COUNT:
        failures.append("received %d of %d" % (len(received), COUNT))
    for i, (got, sent) in enumerate(zip(received, expected)):
        if got != sent:
            failures.append("message %d differs" % i)
            continue
        pose = pose_t.decode(got)
        if pose.sequence != i or pose.encode() != sent:
            failures.append("message %d: sequence %d or re-encoding differs" % (i, pose.sequence))
    for f in failures[:20]:
        print("FAILED:", f)
    checks = 3 + COUNT
    print("%d passed, %d failed" % (checks - min(len(failures), checks), min(len(failures), checks)))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
