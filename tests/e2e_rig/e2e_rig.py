"""The Python end of the virtual rig's end-to-end test (e2e_rig_run.sh), on the lcm package from
PyPI and the generated types (PYTHONPATH = the generated python directory). Inside a private
network namespace:
  e2e_rig.py subscribe URL OUT READY_FILE DONE_FILE
      records every FINGERTRACK_POSE (sequence, state, tip) and the last FINGERTRACK_STATUS of
      one daemon run into OUT (one line each, space separated) until DONE_FILE appears.
  e2e_rig.py check OUT TRUTH_CSV REFERENCE_RMSE_MM MIN_TRACKING LOSSY
      the TRACKING tips against the served truth (pose sequence = block id = served frame + 1):
      tip RMSE no worse than 1.5 x the in-process figure on the same frames, at least
      MIN_TRACKING of the poses TRACKING, and no stretch of more than 0.5 s (50 frames)
      without a pose: tracking goes on; LOSSY=1: incomplete buffers were counted by both
      cameras, LOSSY=0: none.
"""
import csv
import math
import os
import sys

import lcm
from fingertrack import pose_t, status_t

POSE = "FINGERTRACK_POSE"
STATUS = "FINGERTRACK_STATUS"
RMSE_FACTOR = 1.5
MAX_POSE_GAP_FRAMES = 50


def subscribe(url, out_path, ready_file, done_file):
    poses, statuses = [], []
    lc = lcm.LCM(url)
    for channel, sink in ((POSE, poses), (STATUS, statuses)):
        subscription = lc.subscribe(channel, lambda ch, data, sink=sink: sink.append(data))
        subscription.set_queue_capacity(0)
    with open(ready_file, "w") as f:
        f.write("subscribed\n")
    # A hang guard, not a timing assertion: the script writes DONE_FILE after the daemon exits.
    idle = 0
    while not os.path.exists(done_file) and idle < 120:
        idle = 0 if lc.handle_timeout(500) > 0 else idle + 1
    while lc.handle_timeout(200) > 0:
        pass
    with open(out_path, "w") as out:
        for data in poses:
            p = pose_t.decode(data)
            out.write("pose %d %d %.9f %.9f %.9f\n" % (p.sequence, p.tracking_state, *p.tip_position))
        if statuses:
            s = status_t.decode(statuses[-1])
            for c in range(s.camera_count):
                out.write("camera %d %d %d %d %d\n" % (c, s.frames_received[c], s.frames_dropped[c],
                                                       s.incomplete[c], s.missing_packets[c]))
            out.write("pairs %d %d\n" % (s.pairs_made, s.pairs_unpaired))
    print("e2e_rig subscriber: %d poses, %d statuses" % (len(poses), len(statuses)))
    return 0


def check(out_path, truth_path, reference_rmse_mm, min_tracking, lossy):
    reference_rmse_mm, min_tracking, lossy = float(reference_rmse_mm), float(min_tracking), lossy == "1"
    with open(truth_path, newline="") as f:
        truth = {int(row["index"]): (float(row["tip_x"]), float(row["tip_y"]), float(row["tip_z"]))
                 for row in csv.DictReader(f)}
    poses, cameras, pairs = [], [], None
    with open(out_path) as f:
        for line in f:
            kind, *fields = line.split()
            if kind == "pose":
                poses.append((int(fields[0]), int(fields[1]), tuple(map(float, fields[2:5]))))
            elif kind == "camera":
                cameras.append(tuple(map(int, fields)))
            elif kind == "pairs":
                pairs = tuple(map(int, fields))
    failures = []
    error_sq, tracked = 0.0, 0
    for sequence, state, tip in poses:
        index = sequence - 1
        if index not in truth:
            failures.append("pose of frame %d, which the rig did not serve" % index)
            continue
        if state == pose_t.TRACKING:
            error_sq += sum((a - b) ** 2 for a, b in zip(tip, truth[index]))
            tracked += 1
    rmse_mm = 1e3 * math.sqrt(error_sq / tracked) if tracked else math.inf
    # One pose per pair the daemon made; the poses it adds while a camera stalls are predicting
    # by design (docs/fingertrackd.md), so the share TRACKING is over the pairs.
    paired = pairs[0] if pairs is not None else len(poses)
    if not poses or tracked < min_tracking * paired:
        failures.append("%d of %d pairs TRACKING, fewer than %.0f %%" % (tracked, paired, 100 * min_tracking))
    indices = [sequence - 1 for sequence, _, _ in poses]
    gap = max((b - a for a, b in zip(indices, indices[1:])), default=0)
    if gap > MAX_POSE_GAP_FRAMES:
        failures.append("%d frames in a row without a pose" % gap)
    if not rmse_mm <= RMSE_FACTOR * reference_rmse_mm:
        failures.append("tip RMSE %.4f mm > %.1f x the in-process %.4f mm"
                        % (rmse_mm, RMSE_FACTOR, reference_rmse_mm))
    if len(cameras) != 2 or pairs is None:
        failures.append("no status of two cameras received")
    else:
        for c, received, dropped, incomplete, missing in cameras:
            print("e2e_rig: camera %d: %d frames received, %d dropped, %d incomplete, %d packets missing"
                  % (c, received, dropped, incomplete, missing))
            if lossy and (incomplete == 0 or missing == 0):
                failures.append("camera %d counted no incomplete buffer under packet loss" % c)
            if not lossy and incomplete != 0:
                failures.append("camera %d counted %d incomplete buffers without packet loss" % (c, incomplete))
        print("e2e_rig: %d pairs, %d frames unpaired" % pairs)
    print("e2e_rig: %d poses, %d TRACKING, longest gap %d frames, tip RMSE %.4f mm (in process on the "
          "same frames %.4f mm)" % (len(poses), tracked, gap, rmse_mm, reference_rmse_mm))
    for f in failures[:20]:
        print("FAILED:", f)
    return 1 if failures else 0


def main():
    if os.environ.get("FT_NETNS") != "1":
        print("FAILED: not inside netns_run.sh")
        return 1
    commands = {"subscribe": (subscribe, 4), "check": (check, 5)}
    if len(sys.argv) < 2 or sys.argv[1] not in commands or len(sys.argv) != 2 + commands[sys.argv[1]][1]:
        print(__doc__)
        return 2
    function, _ = commands[sys.argv[1]]
    return function(*sys.argv[2:])


if __name__ == "__main__":
    sys.exit(main())
