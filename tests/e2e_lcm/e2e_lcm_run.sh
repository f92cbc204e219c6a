#!/bin/sh
# fingertrackd end to end over real udpm multicast (issue 4): a replay published in real time to
#   a C++ subscriber (lcm_subscriber_test: bit-identical to the in-process pipeline, truth,
#   status counts), a Python subscriber (PyPI lcm: bit-identical to the same in-process
#   reference log, truth) and lcm-logger (its log: the same bytes); then lcm-logplayer plays
#   the recorded log to the C++ subscriber again.
#   netns_run.sh e2e_lcm_run.sh FINGERTRACKD CPP_SUBSCRIBER PYTHON E2E_LCM_PY TYPES_DIR REPLAY TMPDIR
# Runs inside a private network namespace (tests/publish/netns_run.sh). Every process it starts
# is killed on the way out, and its work directory removed.
set -eu
if [ "$#" -ne 7 ] || [ "${FT_NETNS:-}" != 1 ]; then
  echo "FAILED: usage: netns_run.sh e2e_lcm_run.sh FINGERTRACKD CPP_SUBSCRIBER PYTHON E2E_LCM_PY TYPES_DIR REPLAY TMPDIR" >&2
  exit 2
fi
fingertrackd=$1 cpp_subscriber=$2 python=$3 e2e_py=$4 types_dir=$5 replay=$6
work=$7/e2e_lcm_$$
url='udpm://239.255.76.67:7667?ttl=0'
# Receivers ask for room for a burst (the kernel default holds fewer than a hundred packets).
recv_url="$url&recv_buf_size=4194304"
export PYTHONPATH="$types_dir"

. "$(dirname "$0")/../support/script_processes.sh"
# Waits for a subscriber's ready file while the subscriber runs (30 s hang guard).
await_ready() {
  tries=0
  while [ ! -e "$1" ]; do
    kill -0 "$2" 2>/dev/null || fail "$3 exited before subscribing"
    tries=$((tries + 1))
    [ "$tries" -lt 600 ] || fail "$3 did not subscribe within 30 s"
    sleep 0.05
  done
}

rm -rf "$work"
mkdir -p "$work"
[ -s "$replay/truth.csv" ] || fail "no replay in $replay (fixture e2e_lcm_render)"
frames=$(($(wc -l < "$replay/frames.csv") - 1))

# What the library's pipeline publishes on the same replay, computed in process.
export FT_E2E_REPLAY="$replay" FT_E2E_REFERENCE="$work/reference.lcmlog"
"$cpp_subscriber" '--gtest_filter=E2eLcmReference.*' > "$work/reference.out" 2>&1 ||
  { cat "$work/reference.out"; fail "the in-process reference run"; }

lcm-logger -q -f --flush-interval=10 "--lcm-url=$recv_url" "$work/recorded.lcmlog" &
logger_pid=$!
pids="$pids $logger_pid"
"$python" "$e2e_py" await-log "$url" "$work/recorded.lcmlog" E2E_PROBE_START || fail "lcm-logger is not recording"

FT_E2E_URL=$recv_url FT_E2E_READY=$work/cpp.ready "$cpp_subscriber" '--gtest_filter=E2eLcm.*' > "$work/cpp.out" 2>&1 &
cpp_pid=$!
pids="$pids $cpp_pid"
"$python" "$e2e_py" subscribe "$recv_url" "$replay" "$work/reference.lcmlog" "$work/py.ready" > "$work/py.out" 2>&1 &
py_pid=$!
pids="$pids $py_pid"
await_ready "$work/cpp.ready" "$cpp_pid" "the C++ subscriber"
await_ready "$work/py.ready" "$py_pid" "the Python subscriber"

# Real time, so that every receiver keeps up; the default URL.
echo "fingertrackd: $frames frames of $replay at --rate 1 over $url"
rc=0
"$fingertrackd" --source "replay:$replay" --calibration "$replay/calibration.yaml" \
  --glove "$replay/glove.yaml" --rate 1 --quiet 2> "$work/daemon.log" || rc=$?
[ "$rc" = 0 ] || { cat "$work/daemon.log" >&2; fail "fingertrackd exited with $rc"; }

failed=0
wait "$cpp_pid" || { failed=1; echo "FAILED: the C++ subscriber" >&2; }
forget "$cpp_pid"
cat "$work/cpp.out"
wait "$py_pid" || { failed=1; echo "FAILED: the Python subscriber" >&2; }
forget "$py_pid"
cat "$work/py.out"

# Everything the daemon sent is in the logger's socket ahead of this probe.
"$python" "$e2e_py" await-log "$url" "$work/recorded.lcmlog" E2E_PROBE_END || failed=1
kill -INT "$logger_pid"
wait "$logger_pid" || { failed=1; echo "FAILED: lcm-logger did not exit cleanly" >&2; }
forget "$logger_pid"
"$python" "$e2e_py" compare-logs "$work/recorded.lcmlog" "$work/reference.lcmlog" || failed=1

rm -f "$work/cpp.ready"
FT_E2E_URL=$recv_url FT_E2E_READY=$work/cpp.ready "$cpp_subscriber" '--gtest_filter=E2eLcm.*' > "$work/playback.out" 2>&1 &
cpp_pid=$!
pids="$pids $cpp_pid"
await_ready "$work/cpp.ready" "$cpp_pid" "the C++ subscriber of the playback"
echo "lcm-logplayer: $work/recorded.lcmlog"
# Faster than recorded: the subscriber's buffers hold far more than a second of poses.
lcm-logplayer --speed=4 "--lcm-url=$url" "$work/recorded.lcmlog" || { failed=1; echo "FAILED: lcm-logplayer" >&2; }
wait "$cpp_pid" || { failed=1; echo "FAILED: the C++ subscriber of the lcm-logplayer playback" >&2; }
forget "$cpp_pid"
cat "$work/playback.out"

[ "$failed" = 0 ] || fail "see above"
echo "e2e_lcm: passed"
