#!/usr/bin/python3
"""fingertrackd as a service, with the real binaries (docs/service.md).

  verify-unit   systemd-analyze verify/security on config/fingertrackd.service; broken copies fail
  notify        READY, STATUS, WATCHDOG only while frames flow, STOPPING over NOTIFY_SOCKET
  signal        SIGTERM/SIGINT: exit 0, both LCM logs complete and decodable to the last status
  install       cmake --install into a fresh prefix: every file there, the installed daemon runs

Every run of the daemon is under the seccomp filter systemd installs for MemoryDenyWriteExecute=,
so the unit's hardening is exercised on the code paths these tests reach.
"""
import argparse
import ctypes
import os
import platform
import select
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time

FAILURES = []


def check(condition, what):
    print(("ok   " if condition else "FAIL ") + what, flush=True)
    if not condition:
        FAILURES.append(what)
    return condition


def fail_now(what):
    print("FAIL " + what, flush=True)
    sys.exit(1)


# ---- MemoryDenyWriteExecute= as systemd implements it (src/shared/seccomp-util.c): mmap with
# PROT_WRITE|PROT_EXEC, mprotect/pkey_mprotect adding PROT_EXEC and shmat with SHM_EXEC fail with
# EPERM. NoNewPrivileges= is needed to install a filter unprivileged, as in the unit.
def _mdwe_program():
    if platform.machine() != "x86_64":
        fail_now("the MemoryDenyWriteExecute filter here knows x86_64 syscall numbers only")
    ld_w_abs, jeq_k, and_k, ret_k = 0x20, 0x15, 0x54, 0x06
    allow, deny = 0x7FFF0000, 0x00050000 | 1  # SECCOMP_RET_ALLOW, SECCOMP_RET_ERRNO | EPERM
    audit_arch_x86_64 = 0xC000003E
    nr_mmap, nr_mprotect, nr_shmat, nr_pkey_mprotect = 9, 10, 30, 329
    arg2 = 16 + 2 * 8  # seccomp_data.args[2], low word (little endian)
    # (code, jt, jf, k)
    program = [
        (ld_w_abs, 0, 0, 4), (jeq_k, 1, 0, audit_arch_x86_64), (ret_k, 0, 0, allow),
        (ld_w_abs, 0, 0, 0),
        (jeq_k, 4, 0, nr_mmap), (jeq_k, 6, 0, nr_mprotect), (jeq_k, 5, 0, nr_pkey_mprotect),
        (jeq_k, 7, 0, nr_shmat), (ret_k, 0, 0, allow),
        # mmap
        (ld_w_abs, 0, 0, arg2), (and_k, 0, 0, 0x6), (jeq_k, 6, 7, 0x6),
        # mprotect, pkey_mprotect
        (ld_w_abs, 0, 0, arg2), (and_k, 0, 0, 0x4), (jeq_k, 3, 4, 0x4),
        # shmat
        (ld_w_abs, 0, 0, arg2), (and_k, 0, 0, 0o100000), (jeq_k, 0, 1, 0o100000),
        (ret_k, 0, 0, deny), (ret_k, 0, 0, allow),
    ]
    return b"".join(struct.pack("=HBBI", *instruction) for instruction in program), len(program)


_MDWE_BYTES, _MDWE_LENGTH = _mdwe_program()


def apply_memory_deny_write_execute():
    """preexec_fn: runs in the child between fork and exec."""
    libc = ctypes.CDLL(None, use_errno=True)
    filters = ctypes.create_string_buffer(_MDWE_BYTES, len(_MDWE_BYTES))

    class SockFprog(ctypes.Structure):
        _fields_ = [("len", ctypes.c_ushort), ("filter", ctypes.c_void_p)]

    prog = SockFprog(_MDWE_LENGTH, ctypes.cast(filters, ctypes.c_void_p))
    pr_set_no_new_privs, pr_set_seccomp, seccomp_mode_filter = 38, 22, 2
    if libc.prctl(pr_set_no_new_privs, 1, 0, 0, 0) != 0:
        os._exit(120)
    if libc.prctl(pr_set_seccomp, seccomp_mode_filter, ctypes.byref(prog), 0, 0) != 0:
        os._exit(121)


def check_filter_bites():
    """The filter must refuse a writable executable mapping and allow a writable one."""
    probe = ("import mmap, sys\n"
             "mmap.mmap(-1, 4096, prot=mmap.PROT_READ | mmap.PROT_WRITE)\n"
             "try:\n"
             "    mmap.mmap(-1, 4096, prot=mmap.PROT_READ | mmap.PROT_WRITE | mmap.PROT_EXEC)\n"
             "except PermissionError:\n"
             "    sys.exit(0)\n"
             "sys.exit(3)\n")
    done = subprocess.run([sys.executable, "-c", probe], preexec_fn=apply_memory_deny_write_execute)
    if done.returncode != 0:
        fail_now("the MemoryDenyWriteExecute filter does not refuse W+X memory (exit %d)"
                 % done.returncode)


# ---- systemd's notify protocol, received on our own socket
class NotifySocket:
    def __init__(self, directory):
        self.path = os.path.join(directory, "notify")
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(self.path)
        self.messages = []  # (time.monotonic(), "KEY=value")
        self.wall_messages = []  # (time.time(), "KEY=value"), to compare with LCM log times

    def receive(self, timeout_s):
        readable, _, _ = select.select([self.sock], [], [], timeout_s)
        if not readable:
            return False
        data = self.sock.recv(4096).decode()
        now, wall = time.monotonic(), time.time()
        for line in data.split("\n"):
            if line:
                self.messages.append((now, line))
                self.wall_messages.append((wall, line))
        return True

    def wait_for(self, predicate, process, limit_s):
        end = time.monotonic() + limit_s
        while time.monotonic() < end:
            if any(predicate(m) for _, m in self.messages):
                return True
            if process.poll() is not None:
                self.drain()
                return any(predicate(m) for _, m in self.messages)
            self.receive(0.1)
        return False

    def drain(self):
        while self.receive(0.0):
            pass

    def close(self):
        self.sock.close()
        os.unlink(self.path)


def run_daemon(daemon, arguments, notify, watchdog_usec):
    env = dict(os.environ, NOTIFY_SOCKET=notify.path, WATCHDOG_USEC=str(watchdog_usec))
    env.pop("WATCHDOG_PID", None)
    return subprocess.Popen([daemon, "--quiet"] + arguments, env=env,
                            preexec_fn=apply_memory_deny_write_execute)


def finish(process, notify, limit_s):
    end = time.monotonic() + limit_s
    while process.poll() is None and time.monotonic() < end:
        notify.receive(0.1)
    if process.poll() is None:
        process.kill()
        process.wait()
        fail_now("fingertrackd did not exit within %.0f s" % limit_s)
    notify.drain()
    return process.returncode


# ---- LCM event logs (lcm/eventlog.c: sync word, event number, timestamp, channel, data)
def read_event_log(path):
    with open(path, "rb") as f:
        data = f.read()
    events, offset = [], 0
    header = struct.Struct(">IqqII")
    while offset < len(data):
        if len(data) - offset < header.size:
            return events, "a truncated event header at byte %d" % offset
        sync, _, utime, channel_length, data_length = header.unpack_from(data, offset)
        if sync != 0xEDA1DA01:
            return events, "no sync word at byte %d" % offset
        start = offset + header.size
        end = start + channel_length + data_length
        if end > len(data):
            return events, "a truncated event at byte %d" % offset
        channel = data[start:start + channel_length].decode()
        events.append((channel, data[start + channel_length:end], utime))
        offset = end
    return events, None


def decode_events(path, label):
    import fingertrack  # the generated Python types (PYTHONPATH)
    types = {"FINGERTRACK_POSE": fingertrack.pose_t, "FINGERTRACK_POSE_PREDICTED": fingertrack.pose_t,
             "FINGERTRACK_GRAB": fingertrack.grab_event_t, "FINGERTRACK_STATUS": fingertrack.status_t,
             "FINGERTRACK_BLOBS": fingertrack.blobs_t,
             "FINGERTRACK_DEBUG_IMAGE": fingertrack.debug_image_t}
    events, damage = read_event_log(path)
    check(damage is None, "%s: complete to its last byte (%s)" % (label, damage or "%d events" % len(events)))
    decoded, undecodable = [], []
    for channel, payload, _ in events:
        try:
            decoded.append((channel, types[channel].decode(payload)))
        except (KeyError, ValueError, struct.error) as error:
            undecodable.append("%s: %r" % (channel, error))
    check(not undecodable, "%s: every event decodes as its channel's type %s" % (label, undecodable[:3]))
    return decoded


def count(decoded, channel):
    return sum(1 for c, _ in decoded if c == channel)


# ---- the tests
def unit_problems(unit_path):
    """What systemd-analyze has to say about a unit: nothing, for a good one."""
    verify = subprocess.run(["systemd-analyze", "verify", "--man=no", unit_path],
                            capture_output=True, text=True)
    problems = [line for line in (verify.stdout + verify.stderr).splitlines() if line.strip()]
    if verify.returncode != 0:
        problems.append("systemd-analyze verify exited %d" % verify.returncode)
    return problems


def exposure_within(unit_path, threshold):
    # --threshold counts tenths of the 0-10 exposure scale.
    security = subprocess.run(["systemd-analyze", "security", "--offline=yes",
                               "--threshold=%d" % round(10 * threshold), unit_path],
                              capture_output=True, text=True)
    overall = [l.strip() for l in security.stdout.splitlines() if "Overall exposure" in l]
    return security.returncode == 0, overall[0] if overall else security.stderr.strip()


def write_unit(directory, name, text):
    path = os.path.join(directory, name)
    with open(path, "w") as f:
        f.write(text)
    return path


def test_verify_unit(args):
    with open(args.unit) as f:
        shipped = f.read()
    check("ExecStart=/usr/local/bin/fingertrackd --config /usr/local/etc/fingertrack/fingertrackd.yaml"
          in shipped, "the unit starts the installed daemon with the installed config")
    # verify insists the ExecStart binary exists: point it at the build tree's.
    unit = shipped.replace("/usr/local/bin/fingertrackd", args.daemon)
    directory = tempfile.mkdtemp(prefix="unit_")
    good = write_unit(directory, "fingertrackd.service", unit)
    problems = unit_problems(good)
    check(not problems, "systemd-analyze verify finds nothing to say about the unit %s" % problems)

    rated, overall = exposure_within(good, 2.5)
    check(rated, "systemd-analyze security: exposure ≤ 2.5 (%s)" % overall)
    weakened = "\n".join(line for line in unit.splitlines()
                         if not line.startswith(("Protect", "Private", "DynamicUser", "Restrict",
                                                 "SystemCall", "CapabilityBoundingSet")))
    rated, overall = exposure_within(write_unit(directory, "weakened.service", weakened), 2.5)
    check(not rated, "… which the unit without its sandboxing lines exceeds (%s)" % overall)

    broken = {
        "a misspelled key": unit.replace("ProtectSystem=strict", "ProtectSytem=strict"),
        "a bad value": unit.replace("Type=notify", "Type=notifyy"),
        "a key in the wrong section": unit.replace("StartLimitIntervalSec=0\n", "").replace(
            "[Install]", "StartLimitIntervalSec=0\n\n[Install]"),
        "a missing binary": unit.replace(args.daemon, args.daemon + ".missing"),
    }
    for what, text in broken.items():
        check(text != unit, "the broken copy with %s differs from the unit" % what)
        problems = unit_problems(write_unit(directory, "fingertrackd.service", text))
        check(bool(problems), "a unit with %s is refused: %s" % (what, problems[:1]))
    shutil.rmtree(directory)

    hardening = ["NoNewPrivileges=yes", "ProtectSystem=strict", "ProtectHome=yes", "PrivateTmp=yes",
                 "DevicePolicy=closed", "DeviceAllow=char-video4linux rw", "DeviceAllow=char-usb_device rw",
                 "SupplementaryGroups=video", "DynamicUser=yes", "CapabilityBoundingSet=\n",
                 "MemoryDenyWriteExecute=yes", "SystemCallFilter=@system-service",
                 "RestrictAddressFamilies=AF_UNIX AF_INET AF_NETLINK", "WatchdogSec=", "Type=notify",
                 "NotifyAccess=main", "Restart=on-failure", "StateDirectory=fingertrack"]
    missing = [line.strip() for line in hardening if line not in shipped]
    check(not missing, "the unit has every setting docs/service.md explains %s" % missing)


def render_replay_with_gap(sim, directory, before, after, spacing_ns, gap_ns):
    done = subprocess.run([sim, "render", "--scenario", "chess", "--frames", str(before + after),
                           "--out", directory], capture_output=True, text=True)
    if done.returncode != 0:
        fail_now("fingertrack-sim render: " + done.stderr.strip())
    frames = os.path.join(directory, "frames.csv")
    with open(frames) as f:
        lines = f.read().splitlines()
    if lines[0] != "index,t_ns" or len(lines) != before + after + 1:
        fail_now("unexpected frames.csv from fingertrack-sim")
    t0 = int(lines[1].split(",")[1])
    with open(frames, "w") as f:
        f.write("index,t_ns\n")
        for k, line in enumerate(lines[1:]):
            t = t0 + k * spacing_ns + (gap_ns if k >= before else 0)
            f.write("%s,%d\n" % (line.split(",")[0], t))


def test_notify(args):
    work = tempfile.mkdtemp(prefix="notify_")
    replay = os.path.join(work, "replay")
    # Frames far enough apart that even a slow machine tracks each before the next is due, so
    # the replay really waits the whole gap; every frame then feeds the watchdog.
    before, after, spacing_ns, gap_ns = 4, 4, 400_000_000, 3_000_000_000
    render_replay_with_gap(args.sim, replay, before, after, spacing_ns, gap_ns)
    notify = NotifySocket(work)
    log = os.path.join(work, "out.lcmlog")
    watchdog_usec = 200_000  # fed at most every 100 ms while frames flow
    process = run_daemon(args.daemon, ["--source", "replay:" + replay, "--rate", "1",
                                       "--lcm-url", "file://%s?mode=w" % log], notify, watchdog_usec)
    code = finish(process, notify, 60)
    messages = [m for _, m in notify.messages]
    check(code == 0, "fingertrackd exits 0 at the end of the replay (%d)" % code)
    check(bool(messages) and messages[0] == "READY=1", "READY=1 is the first message (%s)" % messages[:1])
    statuses = [m for m in messages if m.startswith("STATUS=")]
    check(len(statuses) >= 2 and all(" sets" in m and "fps" in m for m in statuses),
          "STATUS= lines carry the live status (%d, last %r)" % (len(statuses), statuses[-1:]))
    check(bool(messages) and messages[-1] == "STOPPING=1", "STOPPING=1 is the last message (%s)" % messages[-1:])

    # When the poses were written (the log's event times, host wall clock) against when the
    # feeds arrived.
    events, damage = read_event_log(log)
    check(damage is None, "the LCM log is complete (%s)" % damage)
    pose_times = [utime * 1e-6 for channel, _, utime in events if channel == "FINGERTRACK_POSE"]
    check(len(pose_times) == before + after, "every frame before and after the gap was tracked (%d poses)"
          % len(pose_times))
    feeds = [t for t, m in notify.wall_messages if m == "WATCHDOG=1"]
    if len(pose_times) == before + after:
        gap_start, gap_end = pose_times[before - 1], pose_times[before]
        check(gap_end - gap_start >= 2.0, "the daemon waited for the frame after the gap (%.2f s)"
              % (gap_end - gap_start))
        # The last frame before the gap is fed just after its pose is written; allow for that.
        during = [t for t in feeds if gap_start + 0.25 < t < gap_end]
        check(not during, "no WATCHDOG=1 while no frames flow (%d in the %.2f s gap)"
              % (len(during), gap_end - gap_start))
        fed_before = [t for t in feeds if t <= gap_start + 0.25]
        fed_after = [t for t in feeds if t >= gap_end]
        check(len(fed_before) >= 2 and len(fed_after) >= 2,
              "WATCHDOG=1 while frames flow, before and after the gap (%d, %d)"
              % (len(fed_before), len(fed_after)))
    notify.close()
    shutil.rmtree(work)


def test_signal(args):
    signum = {"TERM": signal.SIGTERM, "INT": signal.SIGINT}[args.signal]
    work = tempfile.mkdtemp(prefix="signal_")
    notify = NotifySocket(work)
    log, record = os.path.join(work, "out.lcmlog"), os.path.join(work, "record.lcmlog")
    process = run_daemon(args.daemon, ["--source", "sim", "--lcm-url", "file://%s?mode=w" % log,
                                       "--record", record], notify, 200_000)
    # Frames flow once the watchdog is fed; a few status periods later the signal comes.
    if not notify.wait_for(lambda m: m == "WATCHDOG=1", process, 60):
        process.kill()
        fail_now("the endless sim source never delivered a frame (exit %s)" % process.poll())
    notify.wait_for(lambda m: False, process, 2.5)
    check(process.poll() is None, "the endless sim source is still running before SIG%s" % args.signal)
    process.send_signal(signum)
    signalled = time.monotonic()
    code = finish(process, notify, 10)  # a hang detector, not a speed requirement
    print("     exited %.2f s after SIG%s" % (time.monotonic() - signalled, args.signal))
    check(code == 0, "SIG%s: fingertrackd exits 0 (%d)" % (args.signal, code))
    messages = [m for _, m in notify.messages]
    check(bool(messages) and messages[-1] == "STOPPING=1", "STOPPING=1 is the last message")

    published = decode_events(log, "--lcm-url log")
    recorded = decode_events(record, "--record log")
    for label, events in (("--lcm-url log", published), ("--record log", recorded)):
        poses = count(events, "FINGERTRACK_POSE")
        check(poses > 0 and count(events, "FINGERTRACK_STATUS") >= 2, "%s: poses and statuses (%d poses)" % (label, poses))
        last_channel, last = events[-1] if events else ("", None)
        check(last_channel == "FINGERTRACK_STATUS", "%s: the final status is the last event (%s)" % (label, last_channel))
        # Written after the loop ended, the final status counts every pose before it.
        if last is not None and last_channel == "FINGERTRACK_STATUS":
            check(last.pairs_made == poses, "%s: final status counts %d sets, the log holds %d poses"
                  % (label, last.pairs_made, poses))
    check(count(recorded, "FINGERTRACK_BLOBS") == count(recorded, "FINGERTRACK_POSE"),
          "--record log: the blobs of every tracked set")
    check(count(recorded, "FINGERTRACK_POSE") == count(published, "FINGERTRACK_POSE"),
          "both logs hold the same poses")
    # LCM's own reader plays the record to its end: lcm-logplayer into a log of its own.
    copy = os.path.join(work, "played.lcmlog")
    played = subprocess.run(["lcm-logplayer", "--speed=1000", "--lcm-url=file://%s?mode=w" % copy, record],
                            capture_output=True, text=True, timeout=60)
    original, _ = read_event_log(record)
    replayed, _ = read_event_log(copy) if os.path.exists(copy) else ([], None)
    check(played.returncode == 0 and [e[:2] for e in replayed] == [e[:2] for e in original],
          "lcm-logplayer plays every recorded event (%d of %d) %s"
          % (len(replayed), len(original), played.stderr.strip()[:200]))
    notify.close()
    shutil.rmtree(work)


def test_install(args):
    prefix = tempfile.mkdtemp(prefix="install_")
    done = subprocess.run(["cmake", "--install", args.build, "--prefix", prefix], capture_output=True, text=True)
    if done.returncode != 0:
        fail_now("cmake --install: " + done.stderr.strip())
    expected = ["bin/fingertrackd", "bin/fingertrack-sim", "bin/fingertrack-bench",
                "etc/fingertrack/fingertrackd.yaml", "etc/fingertrack/glove.yaml",
                "lib/systemd/system/fingertrackd.service", "share/doc/fingertrack/service.md",
                "include/fingertrack/pose_t.hpp", "include/fingertrack/c/fingertrack_pose_t.h",
                "share/fingertrack/c/fingertrack_pose_t.c", "share/fingertrack/lcmtypes/pose_t.lcm",
                "share/fingertrack/python/fingertrack/pose_t.py",
                "share/fingertrack/python/fingertrack/pose_extrapolation.py",
                "share/fingertrack/java/fingertrack/pose_t.java"]
    headers = os.path.join(args.source, "include")
    for root, _, files in os.walk(os.path.join(headers, "fingertrack")):
        expected += [os.path.join("include", os.path.relpath(os.path.join(root, f), headers))
                     for f in files if f.endswith(".hpp")]
    missing = [f for f in expected if not os.path.isfile(os.path.join(prefix, f))]
    check(not missing, "cmake --install puts %d files in place %s" % (len(expected), missing[:5]))
    for binary in ("fingertrackd", "fingertrack-sim", "fingertrack-bench"):
        check(os.access(os.path.join(prefix, "bin", binary), os.X_OK), "bin/%s is executable" % binary)

    daemon, config = os.path.join(prefix, "bin/fingertrackd"), os.path.join(prefix, "etc/fingertrack/fingertrackd.yaml")
    installed = subprocess.run([daemon, "--config", config, "--print-config"], capture_output=True, text=True)
    reference = subprocess.run([args.daemon, "--config", os.path.join(args.source, "config/fingertrackd.yaml"),
                                "--print-config"], capture_output=True, text=True)
    check(installed.returncode == 0 and "source:" in installed.stdout,
          "the installed fingertrackd reads the installed config (%d %s)" % (installed.returncode, installed.stderr.strip()))
    check(installed.stdout == reference.stdout, "… to the same effective configuration as the source tree's")

    unit_path = os.path.join(prefix, "lib/systemd/system/fingertrackd.service")
    with open(unit_path) as f:
        unit = f.read()
    check("ExecStart=%s --config %s --quiet\n" % (daemon, config) in unit,
          "the installed unit starts the installed daemon with the installed config")
    settings = [line for line in unit.splitlines() if not line.startswith("#")]
    check(not [line for line in settings if "/usr/local" in line],
          "no /usr/local path is left in the installed unit's settings")
    problems = unit_problems(unit_path)
    check(not problems, "systemd-analyze verify passes on the installed unit %s" % problems)

    # The installed C++ types and client helper compile on their own.
    source = os.path.join(prefix, "use_types.cpp")
    with open(source, "w") as f:
        f.write('#include <fingertrack/pose_t.hpp>\n#include <fingertrack/publish/pose_extrapolation.hpp>\n'
                'int main() { fingertrack::pose_t pose{}; return pose.getEncodedSize() > 0 ? 0 : 1; }\n')
    compiled = subprocess.run(["c++", "-std=c++20", "-fsyntax-only", "-isystem", "/usr/include/eigen3",
                               "-I", os.path.join(prefix, "include"), source], capture_output=True, text=True)
    check(compiled.returncode == 0, "the installed generated types and client helper compile %s"
          % compiled.stderr.strip()[:300])
    shutil.rmtree(prefix)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("test", choices=["verify-unit", "notify", "signal", "install"])
    parser.add_argument("--daemon", required=True)
    parser.add_argument("--sim")
    parser.add_argument("--unit")
    parser.add_argument("--signal", choices=["TERM", "INT"])
    parser.add_argument("--build")
    parser.add_argument("--source")
    args = parser.parse_args()
    if args.test in ("notify", "signal"):
        check_filter_bites()
    {"verify-unit": test_verify_unit, "notify": test_notify, "signal": test_signal,
     "install": test_install}[args.test](args)
    if FAILURES:
        print("%d check(s) failed" % len(FAILURES))
        sys.exit(1)


if __name__ == "__main__":
    main()
