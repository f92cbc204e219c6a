#!/usr/bin/env python3
"""Soak (issue 8): fingertrackd on the sim source at 240 fps, real time, publishing over udpm in a
private network namespace, for --seconds after a warm-up. Asserts, from what can be seen outside
the daemon:
  - zero daemon-side drops: the last FINGERTRACK_STATUS counts no frame dropped, incomplete or
    left unpaired and no message dropped by the publisher;
  - resident memory (/proc/PID/status VmRSS, sampled every second after the warm-up) grows by at
    most --max-rss-growth-kib (1 MiB) from the first sample to the last;
  - latency p99 stable: the median of the statuses' latency_p99_us (frame pair complete ->
    lcm_publish returned, over the daemon's last 4096 sets) in the last third of the run is at
    most 2x the median in the first third.
It prints the figures (and --json FILE writes them). CI runs 60 s (ctest soak_short); the
documented long run is `tests/soak/soak.py --daemon build/release/tools/daemon/fingertrackd
--types-dir build/release/src/lcmtypes/generated/python --seconds 600`.
"""
import argparse
import json
import os
import shutil
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import udpm_netns  # noqa: E402

CONFIG = """%YAML:1.0
---
source:
  spec: "sim"
  sim:
    fps_hz: {fps}
    rate: 1
"""


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--daemon", required=True, help="the fingertrackd binary")
    parser.add_argument("--types-dir", required=True, help="the generated Python LCM types (FT_LCM_PYTHON_DIR)")
    parser.add_argument("--seconds", type=float, default=60.0, help="measured time after the warm-up")
    parser.add_argument("--warmup", type=float, default=5.0, help="seconds before the first RSS sample")
    parser.add_argument("--fps", type=float, default=240.0)
    parser.add_argument("--max-rss-growth-kib", type=int, default=1024)
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    udpm_netns.enter_private_netns()
    sys.path.insert(0, args.types_dir)
    from fingertrack import status_t

    work = tempfile.mkdtemp(prefix="ft_soak_")
    config = os.path.join(work, "soak.yaml")
    with open(config, "w") as f:
        f.write(CONFIG.format(fps=args.fps))
    sock = udpm_netns.listen(timeout_s=0.2)
    total = args.warmup + args.seconds
    # The daemon stops itself a little after the last sample.
    daemon = udpm_netns.start_daemon(args.daemon, ["--config", config, "--seconds", str(total + 2.0)],
                                     os.path.join(work, "daemon.log"))
    statuses, rss = [], []
    start = time.monotonic()
    next_sample = start + args.warmup
    try:
        while daemon.poll() is None:
            now = time.monotonic()
            if now >= next_sample and now - start <= total:
                rss.append((now - start, udpm_netns.rss_kib(daemon.pid)))
                next_sample += 1.0
            message = udpm_netns.receive(sock)
            if message and message[0] == "FINGERTRACK_STATUS":
                statuses.append((time.monotonic() - start, status_t.decode(message[1])))
        code = daemon.wait()
    finally:
        udpm_netns.stop(daemon)
    with open(os.path.join(work, "daemon.log")) as f:
        log = f.read()
    shutil.rmtree(work, ignore_errors=True)
    if code != 0:
        udpm_netns.fail("fingertrackd exited with %d:\n%s" % (code, log))
    if len(rss) < args.seconds * 0.9 or len(statuses) < args.seconds * 0.5:
        udpm_netns.fail("%d RSS samples and %d statuses in %.0f s" % (len(rss), len(statuses), args.seconds))

    last = statuses[-1][1]
    measured = [(t, s) for t, s in statuses if t >= args.warmup]
    third = args.seconds / 3.0
    first_third = [s.latency_p99_us for t, s in measured if t < args.warmup + third]
    last_third = [s.latency_p99_us for t, s in measured if t >= args.warmup + 2 * third]
    if not first_third or not last_third:
        udpm_netns.fail("no status in the first or the last third")
    sets = last.pairs_made
    figures = {
        "seconds": args.seconds,
        "warmup_s": args.warmup,
        "fps_configured": args.fps,
        "frames_received": list(last.frames_received),
        "sets_per_s": sets / last.uptime_s if last.uptime_s > 0 else 0.0,
        "frames_dropped": sum(last.frames_dropped),
        "incomplete": sum(last.incomplete),
        "pairs_unpaired": last.pairs_unpaired,
        "messages_dropped": last.messages_dropped,
        "rss_first_kib": rss[0][1],
        "rss_last_kib": rss[-1][1],
        "rss_max_kib": max(v for _, v in rss),
        "rss_growth_kib": rss[-1][1] - rss[0][1],
        "latency_p99_first_third_us": statistics.median(first_third),
        "latency_p99_last_third_us": statistics.median(last_third),
        "latency_p50_last_us": last.latency_p50_us,
        "processing_p99_last_us": last.processing_p99_us,
        "statuses": len(statuses),
    }
    print(json.dumps(figures, indent=2))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(figures, f, indent=2)

    problems = []
    for key in ("frames_dropped", "incomplete", "pairs_unpaired", "messages_dropped"):
        if figures[key] != 0:
            problems.append("%s = %d, expected 0" % (key, figures[key]))
    if figures["rss_growth_kib"] > args.max_rss_growth_kib:
        problems.append("RSS grew by %d KiB (limit %d)" % (figures["rss_growth_kib"], args.max_rss_growth_kib))
    if figures["latency_p99_last_third_us"] > 2.0 * figures["latency_p99_first_third_us"]:
        problems.append("latency p99 %.0f us in the last third, more than 2x the first third's %.0f us"
                        % (figures["latency_p99_last_third_us"], figures["latency_p99_first_third_us"]))
    if problems:
        udpm_netns.fail("; ".join(problems))
    print("soak: passed (%.0f s at %.0f fps configured, %.1f sets/s)" % (args.seconds, args.fps, figures["sets_per_s"]))


if __name__ == "__main__":
    main()
