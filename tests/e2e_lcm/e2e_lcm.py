"""The Python end of the end-to-end test (e2e_lcm_run.sh), on the lcm package from PyPI and the
generated types (PYTHONPATH = the generated python directory). Inside a private network
namespace:
  e2e_lcm.py subscribe URL REPLAY_DIR REFERENCE_LOG READY_FILE
      receives FINGERTRACK_POSE and FINGERTRACK_POSE_PREDICTED of one daemon run; every message
      must be the bytes of the reference log (what the in-process pipeline publishes on the same
      replay, written by lcm_subscriber_test), none lost, and the TRACKING tips close to
      truth.csv.
  e2e_lcm.py await-log URL LOG CHANNEL
      publishes an empty message on CHANNEL until lcm-logger has written one to LOG: the logger
      is subscribed (before a run) or has handled everything sent before (after it).
  e2e_lcm.py compare-logs RECORDED REFERENCE
      the pose, predicted pose and grab messages of both logs are the same bytes.
"""
import csv
import math
import os
import sys
import time

import lcm
from fingertrack import pose_t

POSE = "FINGERTRACK_POSE"
PREDICTED = "FINGERTRACK_POSE_PREDICTED"
GRAB = "FINGERTRACK_GRAB"
COMPARED = (POSE, PREDICTED, GRAB)
# The benchmark's chess goal for the tip RMSE of TRACKING poses (it measures about 0.07 mm).
TIP_RMSE_LIMIT_M = 0.3e-3


def log_messages(path, channels):
    """channel -> [bytes] in log order. A log being written may end in a partial event, which
    the reader stops at."""
    messages = {channel: [] for channel in channels}
    log = lcm.EventLog(path, "r")
    for event in log:
        if event.channel in messages:
            messages[event.channel].append(event.data)
    log.close()
    return messages


def read_truth(path):
    with open(path, newline="") as f:
        return [(int(row["t_ns"]), (float(row["tip_x"]), float(row["tip_y"]), float(row["tip_z"])))
                for row in csv.DictReader(f)]


def subscribe(url, replay_dir, reference_log, ready_file):
    truth = read_truth(os.path.join(replay_dir, "truth.csv"))
    count = len(truth)
    received = {POSE: [], PREDICTED: []}
    lc = lcm.LCM(url)
    for channel in received:
        subscription = lc.subscribe(channel, lambda ch, data: received[ch].append(data))
        # LCM drops beyond 30 queued messages per subscription unless told otherwise.
        subscription.set_queue_capacity(0)
    with open(ready_file, "w") as f:
        f.write("subscribed\n")
    # A hang guard, not a timing assertion: stop after 30 s without a message (the daemon starts
    # after this file appears).
    while (len(received[POSE]) < count or len(received[PREDICTED]) < count) \
            and lc.handle_timeout(30000) > 0:
        pass

    expected = log_messages(reference_log, (POSE, PREDICTED))
    failures = []
    for channel in (POSE, PREDICTED):
        if len(expected[channel]) != count:
            failures.append("reference log has %d %s of %d" % (len(expected[channel]), channel, count))
        if len(received[channel]) != count:
            failures.append("received %d %s of %d" % (len(received[channel]), channel, count))
        for i, (got, want) in enumerate(zip(received[channel], expected[channel])):
            if got != want:
                failures.append("%s %d differs from the reference" % (channel, i))
    error_sq, tracked = 0.0, 0
    for i, data in enumerate(received[POSE]):
        pose = pose_t.decode(data)
        if pose.encode() != data:
            failures.append("pose %d does not re-encode to its bytes" % i)
        if pose.sequence != i or pose.utime != truth[i][0] // 1000:
            failures.append("pose %d: sequence %d, utime %d" % (i, pose.sequence, pose.utime))
        if pose.tracking_state == pose_t.TRACKING:
            error_sq += sum((a - b) ** 2 for a, b in zip(pose.tip_position, truth[i][1]))
            tracked += 1
    rmse = math.sqrt(error_sq / tracked) if tracked else math.inf
    if tracked <= count * 9 // 10:
        failures.append("only %d of %d poses TRACKING" % (tracked, count))
    if not rmse <= TIP_RMSE_LIMIT_M:
        failures.append("tip RMSE %.4f mm > %.1f mm" % (rmse * 1e3, TIP_RMSE_LIMIT_M * 1e3))
    print("e2e Python subscriber: %d poses, %d predicted, %d tracking, tip RMSE %.4f mm"
          % (len(received[POSE]), len(received[PREDICTED]), tracked, rmse * 1e3))
    return report(failures)


def await_log(url, log_path, channel):
    lc = lcm.LCM(url)
    # 10 s: a hang guard. lcm-logger writes its file out only when an event arrives after its
    # flush interval, so the probes also push the earlier ones to disk.
    for _ in range(500):
        lc.publish(channel, b"")
        if os.path.exists(log_path) and log_messages(log_path, (channel,))[channel]:
            return 0
        time.sleep(0.02)
    return report(["lcm-logger wrote no %s to %s" % (channel, log_path)])


def compare_logs(recorded_path, reference_path):
    recorded = log_messages(recorded_path, COMPARED)
    reference = log_messages(reference_path, COMPARED)
    failures = []
    for channel in COMPARED:
        if recorded[channel] != reference[channel]:
            failures.append("lcm-logger recorded %d %s, the reference has %d (or bytes differ)"
                            % (len(recorded[channel]), channel, len(reference[channel])))
    print("e2e lcm-logger: %s" % ", ".join("%d %s" % (len(recorded[c]), c) for c in COMPARED))
    return report(failures)


def report(failures):
    for f in failures[:20]:
        print("FAILED:", f)
    return 1 if failures else 0


def main():
    if os.environ.get("FT_NETNS") != "1":
        print("FAILED: not inside netns_run.sh")
        return 1
    commands = {"subscribe": (subscribe, 4), "await-log": (await_log, 3),
                "compare-logs": (compare_logs, 2)}
    if len(sys.argv) < 2 or sys.argv[1] not in commands or len(sys.argv) != 2 + commands[sys.argv[1]][1]:
        print(__doc__)
        return 2
    function, _ = commands[sys.argv[1]]
    return function(*sys.argv[2:])


if __name__ == "__main__":
    sys.exit(main())
