#!/bin/sh
# The virtual rig end to end (issue 6): fingertrack-sim serve on 127.0.0.1 and 127.0.0.2 →
# fingertrackd --source aravis:FT_RIG0,FT_RIG1 (GigE Vision over loopback) → LCM udpm → a Python
# subscriber (PyPI lcm) that checks the fingertips against the served truth, held to 1.5 x the
# tracker's in-process figure on the same frames (e2e_rig_reference), and fingertrack-chess,
# which must print exactly the scripted moves. Then again with 1 % of the GVSP packets lost:
# incomplete buffers are counted and tracking goes on.
#   netns_run.sh e2e_rig_run.sh SIM FINGERTRACKD REFERENCE PYTHON E2E_RIG_PY TYPES_DIR CHESS CHESS_PLAN TMPDIR
# CHESS and CHESS_PLAN may be "none" (the chess part is then skipped, loudly). Runs inside a
# private network namespace (tests/publish/netns_run.sh); every process it starts is killed on
# the way out, and its work directory removed.
set -eu
if [ "$#" -ne 9 ] || [ "${FT_NETNS:-}" != 1 ]; then
  echo "FAILED: usage: netns_run.sh e2e_rig_run.sh SIM FINGERTRACKD REFERENCE PYTHON E2E_RIG_PY TYPES_DIR CHESS CHESS_PLAN TMPDIR" >&2
  exit 2
fi
sim=$1 fingertrackd=$2 reference=$3 python=$4 e2e_py=$5 types_dir=$6 chess=$7 plan=$8
work=$9/e2e_rig_$$
url='udpm://239.255.76.67:7667?ttl=0'
recv_url="$url&recv_buf_size=4194304"
# Small enough for a loaded 2-core machine to track every pair at 100 fps; the full
# 1280 x 1024 measurement is fingertrack-bench rig.
width=640 height=512 fps=100 scenario=chess
export PYTHONPATH="$types_dir"

. "$(dirname "$0")/../support/script_processes.sh"
# Waits until FILE contains TEXT while PID runs (30 s hang guard).
await_text() {
  tries=0
  until [ -e "$1" ] && grep -q "$2" "$1"; do
    kill -0 "$3" 2>/dev/null || { cat "$1" >&2 2>/dev/null || true; fail "$4 exited before it was ready"; }
    tries=$((tries + 1))
    [ "$tries" -lt 600 ] || fail "$4 was not ready within 30 s"
    sleep 0.05
  done
}

rm -rf "$work"
mkdir -p "$work"
ip addr add 127.0.0.2/8 dev lo || fail "cannot add 127.0.0.2 to the namespace's lo"

# run NAME PACKET_LOSS DAEMON_SECONDS MIN_TRACKING LOSSY CHESS_MOVES
run() {
  name=$1 loss=$2 seconds=$3 min_tracking=$4 lossy=$5 moves=$6
  dir=$work/$name
  mkdir -p "$dir"
  # --seconds: a hang guard; the script stops it with SIGTERM once the daemon is done.
  "$sim" serve --scenario "$scenario" --width "$width" --height "$height" --fps "$fps" \
    --packet-loss "$loss" --interfaces 127.0.0.1,127.0.0.2 --serials FT_RIG0,FT_RIG1 \
    --out "$dir" --seconds 240 > "$dir/serve.out" 2>&1 &
  serve_pid=$!
  pids="$pids $serve_pid"
  await_text "$dir/serve.out" serving "$serve_pid" "fingertrack-sim serve"

  "$python" "$e2e_py" subscribe "$recv_url" "$dir/received.txt" "$dir/py.ready" "$dir/done" > "$dir/py.out" 2>&1 &
  py_pid=$!
  pids="$pids $py_pid"
  await_text "$dir/py.ready" subscribed "$py_pid" "the Python subscriber"

  chess_pid=""
  if [ "$moves" -gt 0 ]; then
    "$chess" --lcm-url "$recv_url" --moves "$moves" --seconds 200 > "$dir/moves.txt" 2> "$dir/chess.log" &
    chess_pid=$!
    pids="$pids $chess_pid"
    await_text "$dir/chess.log" listening "$chess_pid" "fingertrack-chess"
  fi

  echo "$name: fingertrackd --source aravis:FT_RIG0,FT_RIG1 for $seconds s ($width x $height at $fps fps, packet loss $loss)"
  rc=0
  "$fingertrackd" --source aravis:FT_RIG0,FT_RIG1 --calibration "$dir/calibration.yaml" \
    --glove "$dir/glove.yaml" --config "$dir/fingertrackd.yaml" --seconds "$seconds" --quiet \
    2> "$dir/daemon.log" || rc=$?
  [ "$rc" = 0 ] || { cat "$dir/daemon.log" >&2; fail "$name: fingertrackd exited with $rc"; }
  touch "$dir/done"
  wait "$py_pid" || { cat "$dir/py.out"; fail "$name: the Python subscriber"; }
  forget "$py_pid"
  cat "$dir/py.out"
  kill -TERM "$serve_pid"
  wait "$serve_pid" || { cat "$dir/serve.out"; fail "$name: fingertrack-sim serve did not exit cleanly"; }
  forget "$serve_pid"
  grep -E "^camera|^truth" "$dir/serve.out"

  # The frames the daemon measured (its TRACKING poses), and the tracker on the same frames in
  # process. Not every pose: while a camera is missing a frame the daemon publishes predicted
  # poses (docs/fingertrackd.md), and the reference tracking those frames from images the
  # daemon never had would hold it to a filter that saw more.
  awk '$1 == "pose" && $3 == 1 { print $2 - 1 }' "$dir/received.txt" > "$dir/tracked.txt"
  [ -s "$dir/tracked.txt" ] || fail "$name: the daemon published no pose"
  "$reference" "$scenario" "$width" "$height" "$fps" "$dir/calibration.yaml" "$dir/glove.yaml" \
    "$dir/tracked.txt" > "$dir/reference.out" || fail "$name: e2e_rig_reference"
  echo "$name: in process on the frames the daemon tracked: $(cat "$dir/reference.out")"
  reference_rmse=$(awk '{ print $2 }' "$dir/reference.out")
  "$python" "$e2e_py" check "$dir/received.txt" "$dir/truth.csv" "$reference_rmse" "$min_tracking" "$lossy" ||
    fail "$name: the fingertips against the truth"

  if [ -n "$chess_pid" ]; then
    rc=0
    wait "$chess_pid" || rc=$?
    forget "$chess_pid"
    cat "$dir/chess.log"
    [ "$rc" = 0 ] || fail "$name: fingertrack-chess exited with $rc"
    "$plan" moves "$("$plan" frames "$moves")" > "$dir/expected.txt" || fail "chess_e2e_plan"
    echo "expected: $(tr '\n' ' ' < "$dir/expected.txt")"
    echo "printed:  $(tr '\n' ' ' < "$dir/moves.txt")"
    cmp -s "$dir/expected.txt" "$dir/moves.txt" || fail "$name: fingertrack-chess did not print exactly the scripted moves"
  fi
}

# Three scripted moves take 12.7 s of the scene, which starts with the daemon's acquisition.
chess_moves=3
if [ "$chess" = none ] || [ "$plan" = none ]; then
  echo "NOTE: no chess client given; the chess moves are not checked (this build has no fingertrack-chess)" >&2
  chess_moves=0
fi
run clean 0 15 0.9 0 "$chess_moves"
run lossy 0.01 6 0.9 1 0
echo "e2e_rig: passed"
