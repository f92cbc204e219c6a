#!/usr/bin/env python3
"""Bad inputs to fingertrack's tools, each one a test, and the table in docs/bad_input.md.

Every case runs a real tool (as a user would) on a file or command line that breaks one rule
and asserts what the ground rules promise: exit code 2, exactly one line on stderr that names
the file, the key, the value and the rule, and nothing half-applied (no output file, no LCM log,
no calibration written).

    bad_inputs.py --list                      ids, one per line (CMake registers one test each)
    bad_inputs.py --bin-dir B --run ID        runs one case
    bad_inputs.py --markdown                  the table of docs/bad_input.md
"""
import argparse
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE_DIR = os.path.dirname(os.path.dirname(HERE))
GLOVE = os.path.join(SOURCE_DIR, "config", "glove.yaml")

# A small replay directory (rendered once by the fixture `bad_input_replay`) provides a valid
# calibration, glove and frames.csv for the cases to break one thing in.
REPLAY_ENV = "FT_BAD_INPUT_REPLAY"

# What every daemon case passes so that a run that wrongly starts would leave a log behind.
DAEMON_OUT = ["--lcm-url", "file://{dir}/out.lcmlog?mode=w", "--seconds", "1", "--quiet"]
DAEMON_OUTPUTS = ["out.lcmlog"]


def lcm_log(channel, data):
    """An LCM event log of one event (lcm's file format: sync word, event number, timestamp,
    channel and data lengths, channel, data; big-endian)."""
    name = channel.encode()
    return struct.pack(">IqqII", 0xEDA1DA01, 0, 1, len(name), len(data)) + name + data


def blobs_claiming_billions(env):
    """A recorded frame set whose camera_count claims 2147483647 cameras in 604 bytes (the fuzz
    corpus's regression input)."""
    with open(os.path.join(HERE, "..", "fuzz", "corpus", "blobs_log", "counts-claim-billions"), "rb") as f:
        return lcm_log("FINGERTRACK_BLOBS", f.read())


def read(path):
    with open(path) as f:
        return f.read()


def replaced(path, old, new):
    """The file at path with one exact substring replaced; fails loudly if it is not there."""
    def build(env):
        text = read(path.format(**env))
        if old not in text:
            raise AssertionError(f"{path}: '{old}' not found; the case is out of date")
        return text.replace(old, new, 1)
    return build


def cfg(text):
    return "%YAML:1.0\n---\n" + text


CALIB = "{replay}/calibration.yaml"
FRAMES = "{replay}/frames.csv"

# Each case: id, what the user did (for the table), tool, args, files to write into the case's
# directory ({dir}; a value is text or a function of the environment), the substrings the one
# stderr line must hold (file, key, value, rule), and files that must not exist afterwards.
CASES = [
    # --- daemon configuration -------------------------------------------------------------
    dict(id="config_missing", what="config file does not exist", tool="fingertrackd",
         args=["--config", "{dir}/nope.yaml"] + DAEMON_OUT,
         expect=["nope.yaml", "cannot be opened"], absent=DAEMON_OUTPUTS),
    dict(id="config_syntax", what="config is not YAML (unclosed bracket)", tool="fingertrackd",
         files={"c.yaml": cfg("source: [1, 2\n")}, args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "is not valid YAML"], absent=DAEMON_OUTPUTS),
    dict(id="config_root_sequence", what="config is a list, not a map", tool="fingertrackd",
         files={"c.yaml": cfg("- 1\n- 2\n")}, args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "must be a YAML map"], absent=DAEMON_OUTPUTS),
    dict(id="config_unknown_key", what="misspelt top-level key", tool="fingertrackd",
         files={"c.yaml": cfg("sorce:\n  spec: sim\n")}, args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "sorce", "is not a known key"], absent=DAEMON_OUTPUTS),
    dict(id="config_unknown_nested_key", what="misspelt nested key", tool="fingertrackd",
         files={"c.yaml": cfg("source:\n  sim:\n    fsp_hz: 100\n")},
         args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "source.sim.fsp_hz", "100", "is not a known key"], absent=DAEMON_OUTPUTS),
    dict(id="config_out_of_range", what="negative frame rate", tool="fingertrackd",
         files={"c.yaml": cfg("source:\n  sim:\n    fps_hz: -5\n")},
         args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "source.sim.fps_hz", "-5", "must be in"], absent=DAEMON_OUTPUTS),
    dict(id="config_wrong_type", what="text where a number belongs", tool="fingertrackd",
         files={"c.yaml": cfg("source:\n  sim:\n    rate: fast\n")},
         args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "source.sim.rate", "fast", "must be a number"], absent=DAEMON_OUTPUTS),
    dict(id="config_bad_source", what="unknown source kind", tool="fingertrackd",
         files={"c.yaml": cfg("source:\n  spec: \"usb:0\"\n")},
         args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "source.spec", "usb:0", "must be sim"], absent=DAEMON_OUTPUTS),
    dict(id="config_unknown_scenario", what="unknown simulated scenario", tool="fingertrackd",
         files={"c.yaml": cfg("source:\n  sim:\n    scenario: juggle\n")},
         args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "source.sim.scenario", "juggle", "must be one of static"], absent=DAEMON_OUTPUTS),
    dict(id="config_bad_lcm_url", what="LCM URL without a provider", tool="fingertrackd",
         files={"c.yaml": cfg("lcm:\n  url: \"239.255.76.67:7667\"\n")},
         args=["--config", "{dir}/c.yaml", "--seconds", "1", "--quiet"],
         expect=["c.yaml", "lcm.url", "239.255.76.67:7667", "must be"], absent=[]),
    dict(id="config_threshold_range", what="segmentation threshold above 255", tool="fingertrackd",
         files={"c.yaml": cfg("tracker:\n  reconstruction:\n    segment:\n      threshold: 300\n")},
         args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "tracker.reconstruction.segment.threshold", "300"], absent=DAEMON_OUTPUTS),
    dict(id="config_grab_hysteresis", what="release threshold above the grab threshold",
         tool="fingertrackd",
         files={"c.yaml": cfg("tracker:\n  grab:\n    grab_threshold_deg: 40\n    release_threshold_deg: 55\n")},
         args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "release_threshold_deg", "55"], absent=DAEMON_OUTPUTS),
    dict(id="config_probability", what="gate probability of 1.5", tool="fingertrackd",
         files={"c.yaml": cfg("tracker:\n  filter:\n    gate_probability: 1.5\n")},
         args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "tracker.filter.gate_probability", "1.5"], absent=DAEMON_OUTPUTS),
    dict(id="config_queue_zero", what="a tracking queue of no slots", tool="fingertrackd",
         files={"c.yaml": cfg("pipeline:\n  queue_capacity: 0\n")},
         args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "pipeline.queue_capacity", "0"], absent=DAEMON_OUTPUTS),
    # --- calibration file -------------------------------------------------------------------
    dict(id="calibration_missing", what="calibration file does not exist", tool="fingertrackd",
         args=["--calibration", "{dir}/none.yaml"] + DAEMON_OUT,
         expect=["none.yaml", "cannot be opened"], absent=DAEMON_OUTPUTS),
    dict(id="calibration_no_T", what="calibration without the translation T", tool="fingertrackd",
         files={"cal.yaml": replaced(CALIB, "\nT: ", "\nT_removed: ")},
         args=["--calibration", "{dir}/cal.yaml"] + DAEMON_OUT,
         expect=["cal.yaml", "T", "is required"], absent=DAEMON_OUTPUTS),
    dict(id="calibration_K_shape", what="camera matrix of 2 rows", tool="fingertrackd",
         files={"cal.yaml": replaced(CALIB, "K1: !!opencv-matrix\n   rows: 3", "K1: !!opencv-matrix\n   rows: 2")},
         args=["--calibration", "{dir}/cal.yaml"] + DAEMON_OUT,
         expect=["cal.yaml", "K1"], absent=DAEMON_OUTPUTS),
    dict(id="calibration_negative_focal", what="negative focal length", tool="fingertrackd",
         files={"cal.yaml": replaced(CALIB, "data: [ 1.1085125168440816e+03,", "data: [ -1.1085125168440816e+03,")},
         args=["--calibration", "{dir}/cal.yaml"] + DAEMON_OUT,
         expect=["cal.yaml", "K1", "-1108"], absent=DAEMON_OUTPUTS),
    dict(id="calibration_not_rotation", what="R is not a rotation", tool="fingertrackd",
         files={"cal.yaml": replaced(CALIB, "data: [ -4.8236190979495802e-01,", "data: [ 4.8236190979495802e-01,")},
         args=["--calibration", "{dir}/cal.yaml"] + DAEMON_OUT,
         expect=["cal.yaml", "R", "rotation"], absent=DAEMON_OUTPUTS),
    dict(id="calibration_zero_width", what="image width of 0", tool="fingertrackd",
         files={"cal.yaml": replaced(CALIB, "image_width: 1280", "image_width: 0")},
         args=["--calibration", "{dir}/cal.yaml"] + DAEMON_OUT,
         expect=["cal.yaml", "image_width", "0"], absent=DAEMON_OUTPUTS),
    dict(id="calibration_nan", what="NaN distortion coefficient", tool="fingertrackd",
         files={"cal.yaml": replaced(CALIB, "data: [ -8.0000000000000002e-02,", "data: [ .nan,")},
         args=["--calibration", "{dir}/cal.yaml"] + DAEMON_OUT,
         expect=["cal.yaml", "D1", "finite"], absent=DAEMON_OUTPUTS),
    # --- glove file ---------------------------------------------------------------------------
    dict(id="glove_missing", what="glove file does not exist", tool="fingertrackd",
         args=["--glove", "{dir}/none.yaml"] + DAEMON_OUT,
         expect=["none.yaml", "cannot be opened"], absent=DAEMON_OUTPUTS),
    dict(id="glove_no_links", what="glove without link lengths", tool="fingertrackd",
         files={"g.yaml": replaced(GLOVE, "link_lengths_mm:", "link_length_mm:")},
         args=["--glove", "{dir}/g.yaml"] + DAEMON_OUT,
         expect=["g.yaml", "link_length"], absent=DAEMON_OUTPUTS),
    dict(id="glove_negative_link", what="negative link length", tool="fingertrackd",
         files={"g.yaml": replaced(GLOVE, "[44.0, 26.0, 20.0]", "[44.0, -26.0, 20.0]")},
         args=["--glove", "{dir}/g.yaml"] + DAEMON_OUT,
         expect=["g.yaml", "link_lengths_mm", "-26"], absent=DAEMON_OUTPUTS),
    dict(id="glove_similar_links", what="two links too similar to tell apart", tool="fingertrackd",
         files={"g.yaml": replaced(GLOVE, "[44.0, 26.0, 20.0]", "[44.0, 26.0, 25.0]")},
         args=["--glove", "{dir}/g.yaml"] + DAEMON_OUT,
         expect=["g.yaml", "link_lengths_mm", "3 mm"], absent=DAEMON_OUTPUTS),
    dict(id="glove_two_links", what="two link lengths instead of three", tool="fingertrackd",
         files={"g.yaml": replaced(GLOVE, "[44.0, 26.0, 20.0]", "[44.0, 26.0]")},
         args=["--glove", "{dir}/g.yaml"] + DAEMON_OUT,
         expect=["g.yaml", "link_lengths_mm", "3"], absent=DAEMON_OUTPUTS),
    dict(id="glove_handedness", what="handedness neither left nor right", tool="fingertrackd",
         files={"g.yaml": replaced(GLOVE, "handedness: right", "handedness: middle")},
         args=["--glove", "{dir}/g.yaml"] + DAEMON_OUT,
         expect=["g.yaml", "handedness", "middle", "left or right"], absent=DAEMON_OUTPUTS),
    dict(id="glove_ball_zero", what="ball diameter of 0", tool="fingertrackd",
         files={"g.yaml": replaced(GLOVE, "ball_diameter_mm: 9.0", "ball_diameter_mm: 0")},
         args=["--glove", "{dir}/g.yaml"] + DAEMON_OUT,
         expect=["g.yaml", "ball_diameter_mm", "0"], absent=DAEMON_OUTPUTS),
    dict(id="glove_unknown_key", what="unknown glove key", tool="fingertrackd",
         files={"g.yaml": read(GLOVE) + "ring_finger: true\n"},
         args=["--glove", "{dir}/g.yaml"] + DAEMON_OUT,
         expect=["g.yaml", "ring_finger", "is not a known key"], absent=DAEMON_OUTPUTS),
    # --- replay directory ---------------------------------------------------------------------
    dict(id="replay_missing_dir", what="replay directory does not exist", tool="fingertrackd",
         args=["--source", "replay:{dir}/nowhere"] + DAEMON_OUT,
         expect=["nowhere/calibration.yaml", "cannot be opened"], absent=DAEMON_OUTPUTS),
    dict(id="replay_bad_header", what="frames.csv with a wrong header", tool="fingertrackd",
         copy_replay=True, files={"replay/frames.csv": replaced(FRAMES, "index,t_ns", "idx,time")},
         args=["--source", "replay:{dir}/replay"] + DAEMON_OUT,
         expect=["frames.csv", "line 1", "idx,time", "index,t_ns"], absent=DAEMON_OUTPUTS),
    dict(id="replay_time_backwards", what="frames.csv whose time runs backwards", tool="fingertrackd",
         copy_replay=True, files={"replay/frames.csv": "index,t_ns\n0,0\n1,8333333\n2,4000000\n"},
         args=["--source", "replay:{dir}/replay"] + DAEMON_OUT,
         expect=["frames.csv", "line 4", "2,4000000"], absent=DAEMON_OUTPUTS),
    dict(id="replay_not_a_number", what="frames.csv with text for a time", tool="fingertrackd",
         copy_replay=True, files={"replay/frames.csv": "index,t_ns\n0,zero\n"},
         args=["--source", "replay:{dir}/replay"] + DAEMON_OUT,
         expect=["frames.csv", "line 2", "0,zero"], absent=DAEMON_OUTPUTS),
    dict(id="replay_missing_image", what="a listed frame without its image", tool="fingertrackd",
         copy_replay=True, remove=["replay/right/000001.png"],
         args=["--source", "replay:{dir}/replay"] + DAEMON_OUT,
         expect=["000001.png"], absent=DAEMON_OUTPUTS),
    dict(id="blobs_log_garbage", what="a blobs: log that is not an LCM log", tool="fingertrackd",
         files={"b.lcmlog": "not an lcm log\n"},
         args=["--source", "blobs:{dir}/b.lcmlog", "--calibration", CALIB] + DAEMON_OUT,
         expect=["b.lcmlog"], absent=DAEMON_OUTPUTS),
    dict(id="blobs_log_counts", what="a recorded frame set claiming 2147483647 cameras in 604 bytes",
         tool="fingertrack-calibrate", files={"a.lcmlog": blobs_claiming_billions, "b.lcmlog": blobs_claiming_billions},
         args=["--fit-glove", "{dir}/g.yaml", "--calibration", CALIB, "--glove", GLOVE,
               "--glove-capture", "blobs:{dir}/a.lcmlog",
               "--pivot-capture", "blobs:{dir}/b.lcmlog"],
         expect=["a.lcmlog", "event 0: camera_count", "2147483647", "needs at least 25769803800 bytes"],
         absent=["g.yaml"]),
    # --- YAML files cv::FileStorage would hang on or recurse through --------------------------
    dict(id="yaml_too_large", what="a config file over 1 MiB", tool="fingertrackd",
         files={"c.yaml": cfg("source:\n  spec: sim\n") + "#" * (1 << 20) + "\n"},
         args=["--config", "{dir}/c.yaml"] + DAEMON_OUT,
         expect=["c.yaml", "size", "%d bytes" % (len(cfg("source:\n  spec: sim\n")) + (1 << 20) + 1), "must be at most 1048576 bytes"], absent=DAEMON_OUTPUTS),
    dict(id="yaml_second_document", what="a glove file with a second document (OpenCV loops forever)",
         tool="fingertrackd", files={"g.yaml": cfg("glove_id: 0\n...\n-x\n")},
         args=["--glove", "{dir}/g.yaml"] + DAEMON_OUT,
         expect=["g.yaml", "line 5", "follows the end of the document"], absent=DAEMON_OUTPUTS),
    dict(id="yaml_indented_top", what="a calibration whose top-level keys are indented", tool="fingertrackd",
         files={"cal.yaml": "  image_width: 1280\n"}, args=["--calibration", "{dir}/cal.yaml"] + DAEMON_OUT,
         expect=["cal.yaml", "line 1", "must start at column 0"], absent=DAEMON_OUTPUTS),
    dict(id="yaml_nesting", what="a calibration nesting [ 40 deep", tool="fingertrackd",
         files={"cal.yaml": "image_width: " + "[" * 40 + "1" + "]" * 40 + "\n"},
         args=["--calibration", "{dir}/cal.yaml"] + DAEMON_OUT,
         expect=["cal.yaml", "line 1", "more than 32 deep"], absent=DAEMON_OUTPUTS),
    # --- points CSV (fingertrack-calibrate) -----------------------------------------------------
    dict(id="points_missing", what="points file does not exist", tool="fingertrack-calibrate",
         args=["--points", "{dir}/none.csv", "--image-size", "1280x1024", "--out", "{dir}/cal.yaml"],
         expect=["none.csv", "cannot be opened"], absent=["cal.yaml"]),
    dict(id="points_fields", what="a row of three fields", tool="fingertrack-calibrate",
         files={"p.csv": "t_ns,u0,v0,u1,v1\n1,2,3\n"},
         args=["--points", "{dir}/p.csv", "--image-size", "1280x1024", "--out", "{dir}/cal.yaml"],
         expect=["p.csv", "line 2", "1,2,3", "5 comma-separated fields"], absent=["cal.yaml"]),
    dict(id="points_not_number", what="text for a pixel coordinate", tool="fingertrack-calibrate",
         files={"p.csv": "t_ns,u0,v0,u1,v1\n1,2,x,4,5\n"},
         args=["--points", "{dir}/p.csv", "--image-size", "1280x1024", "--out", "{dir}/cal.yaml"],
         expect=["p.csv", "line 2", "x"], absent=["cal.yaml"]),
    dict(id="points_header", what="points file with a wrong header", tool="fingertrack-calibrate",
         files={"p.csv": "time,x0,y0,x1,y1\n1,2,3,4,5\n"},
         args=["--points", "{dir}/p.csv", "--image-size", "1280x1024", "--out", "{dir}/cal.yaml"],
         expect=["p.csv", "line 1", "t_ns,u0,v0,u1,v1"], absent=["cal.yaml"]),
    dict(id="points_too_few", what="three samples", tool="fingertrack-calibrate",
         files={"p.csv": "t_ns,u0,v0,u1,v1\n1,100,100,110,100\n2,200,150,210,150\n3,300,300,310,300\n"},
         args=["--points", "{dir}/p.csv", "--image-size", "1280x1024", "--out", "{dir}/cal.yaml"],
         expect=["p.csv", "3"], absent=["cal.yaml"]),
    # --- command lines --------------------------------------------------------------------------
    dict(id="cli_image_size", what="--image-size 640by480", tool="fingertrack-calibrate",
         files={"p.csv": "t_ns,u0,v0,u1,v1\n"},
         args=["--points", "{dir}/p.csv", "--image-size", "640by480", "--out", "{dir}/cal.yaml"],
         expect=["--image-size", "640by480", "WIDTHxHEIGHT"], absent=["cal.yaml"]),
    dict(id="cli_unknown_option", what="an option fingertrackd does not have", tool="fingertrackd",
         args=["--frobnicate"] + DAEMON_OUT, expect=["--frobnicate"], absent=DAEMON_OUTPUTS),
    dict(id="cli_rate_negative", what="--rate -1", tool="fingertrackd",
         args=["--rate", "-1"] + DAEMON_OUT, expect=["--rate", "-1"], absent=DAEMON_OUTPUTS),
    dict(id="cli_seconds_text", what="--seconds soon", tool="fingertrackd",
         args=["--lcm-url", "file://{dir}/out.lcmlog?mode=w", "--seconds", "soon"],
         expect=["--seconds", "soon"], absent=DAEMON_OUTPUTS),
    dict(id="cli_source_spec", what="--source aravis: with no camera", tool="fingertrackd",
         args=["--source", "aravis:"] + DAEMON_OUT, expect=["aravis:"], absent=DAEMON_OUTPUTS),
    dict(id="cli_sim_scenario", what="fingertrack-sim render --scenario juggle", tool="fingertrack-sim",
         args=["render", "--scenario", "juggle", "--frames", "2", "--out", "{dir}/r"],
         expect=["scenario", "juggle", "must be one of"], absent=["r"]),
    dict(id="cli_chess_square", what="fingertrack-chess --square-size 0", tool="fingertrack-chess",
         args=["--square-size", "0", "--seconds", "1"], expect=["--square-size", "0", "must be in"], absent=[]),
    dict(id="cli_view_select", what="fingertrack-view --select x", tool="fingertrack-view",
         args=["--select", "x", "--seconds", "1", "--screenshot", "{dir}/shot.png"],
         expect=["--select", "x", "CAMERA:BLOB"], absent=["shot.png"]),
    dict(id="cli_wand_length", what="a wand of length 0", tool="fingertrack-calibrate",
         files={"p.csv": "t_ns,u0,v0,u1,v1\n"},
         args=["--points", "{dir}/p.csv", "--image-size", "1280x1024", "--wand-capture", "blobs:{dir}/w.lcmlog",
               "--wand-length-m", "0", "--out", "{dir}/cal.yaml"],
         expect=["--wand-length-m", "0", "> 0"], absent=["cal.yaml"]),
    dict(id="cli_fit_glove_alone", what="--fit-glove without a calibration", tool="fingertrack-calibrate",
         args=["--fit-glove", "{dir}/g.yaml", "--glove-capture", "blobs:{dir}/a.lcmlog",
               "--pivot-capture", "blobs:{dir}/b.lcmlog"],
         expect=["--calibration", "is required with --fit-glove"], absent=["g.yaml"]),
    dict(id="cli_bench_frames", what="fingertrack-bench accuracy --frames -3", tool="fingertrack-bench",
         args=["accuracy", "--frames", "-3"], expect=["--frames", "-3"], absent=[]),
]

TOOLS = {
    "fingertrackd": "daemon/fingertrackd",
    "fingertrack-calibrate": "calibrate/fingertrack-calibrate",
    "fingertrack-sim": "sim/fingertrack-sim",
    "fingertrack-bench": "bench/fingertrack-bench",
    "fingertrack-chess": "chess/fingertrack-chess",
    "fingertrack-view": "view/fingertrack-view",
}


def run_case(case, bin_dir):
    replay = os.environ.get(REPLAY_ENV, "")
    if any("{replay}" in str(v) for v in [CALIB, FRAMES]) and not os.path.isdir(replay):
        raise AssertionError(f"{REPLAY_ENV}={replay!r} is not a directory (the fixture did not run)")
    work = tempfile.mkdtemp(prefix=f"bad_input_{case['id']}_")
    try:
        env = {"dir": work, "replay": replay}
        if case.get("copy_replay"):
            shutil.copytree(replay, os.path.join(work, "replay"))
        for name, content in case.get("files", {}).items():
            text = content(env) if callable(content) else content
            path = os.path.join(work, name)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "wb" if isinstance(text, bytes) else "w") as f:
                f.write(text)
        for name in case.get("remove", []):
            os.remove(os.path.join(work, name))
        args = [a.format(**env) for a in case["args"]]
        command = [os.path.join(bin_dir, TOOLS[case["tool"]])] + args
        result = subprocess.run(command, cwd=work, capture_output=True, text=True, timeout=60)
        problems = []
        if result.returncode != 2:
            problems.append(f"exit code {result.returncode}, expected 2")
        lines = [line for line in result.stderr.splitlines() if line.strip()]
        if len(lines) != 1:
            problems.append(f"{len(lines)} stderr lines, expected exactly one")
        message = "\n".join(lines)
        for needle in case["expect"]:
            if needle.format(**env) not in message:
                problems.append(f"stderr lacks '{needle}'")
        for name in case.get("absent", []):
            if os.path.exists(os.path.join(work, name)):
                problems.append(f"{name} was written although the input was refused")
        if re.search(r"terminate called|Segmentation|Aborted|what\(\)", result.stderr):
            problems.append("crashed")
        print(f"$ {' '.join(command)}\nexit {result.returncode}\nstderr: {result.stderr.strip()}")
        if problems:
            print("FAILED: " + "; ".join(problems))
            return 1
        print("ok")
        return 0
    finally:
        shutil.rmtree(work, ignore_errors=True)


def markdown():
    rows = ["| # | input | tool | the one line names |", "|---|---|---|---|"]
    for number, case in enumerate(CASES, 1):
        names = ", ".join(f"`{e}`" for e in case["expect"] if "{" not in e)
        rows.append(f"| {number} | {case['what']} (`{case['id']}`) | `{case['tool']}` | {names} |")
    return "\n".join(rows) + "\n"


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--list", action="store_true")
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--run")
    parser.add_argument("--check-doc", help="fails unless this file holds the --markdown table")
    parser.add_argument("--bin-dir")
    args = parser.parse_args()
    if args.bin_dir:
        args.bin_dir = os.path.abspath(args.bin_dir)
    if args.list:
        print("\n".join(case["id"] for case in CASES))
        return 0
    if args.markdown:
        sys.stdout.write(markdown())
        return 0
    if args.check_doc:
        if markdown() not in read(args.check_doc):
            print(f"{args.check_doc} does not hold the current table; regenerate it with "
                  "python3 tests/bad_input/bad_inputs.py --markdown")
            return 1
        return 0
    case = next((c for c in CASES if c["id"] == args.run), None)
    if case is None:
        print(f"unknown case {args.run}")
        return 1
    return run_case(case, args.bin_dir)


if __name__ == "__main__":
    sys.exit(main())
