#!/bin/sh
# fingertrack-chess end to end over real udpm multicast (issue 6): fingertrackd plays the
# simulated chess scenario (--source sim, real time) for the frames of the first MOVES scripted
# moves; fingertrack-chess, subscribed before the daemon starts, must print exactly the moves
# the scenario's move list and timeline say were completed in those frames (chess_e2e_plan), one
# PNG per move in --png-dir, and exit 0 on SIGTERM; a second one with --moves MOVES must print
# the same and exit 0 by itself.
#   netns_run.sh chess_e2e_run.sh FINGERTRACKD FINGERTRACK_CHESS CHESS_E2E_PLAN TMPDIR
# Runs inside a private network namespace (tests/publish/netns_run.sh). Every process it starts
# is killed on the way out, and its work directory removed.
set -eu
if [ "$#" -ne 4 ] || [ "${FT_NETNS:-}" != 1 ]; then
  echo "FAILED: usage: netns_run.sh chess_e2e_run.sh FINGERTRACKD FINGERTRACK_CHESS CHESS_E2E_PLAN TMPDIR" >&2
  exit 2
fi
fingertrackd=$1 chess=$2 plan=$3
work=$4/chess_e2e_$$
moves=3
url='udpm://239.255.76.67:7667?ttl=0'

chess_pid="" counted_pid=""
cleanup() {
  for pid in $chess_pid $counted_pid; do kill "$pid" 2>/dev/null || true; wait "$pid" 2>/dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 130' INT TERM HUP
. "$(dirname "$0")/client_test_functions.sh"

rm -rf "$work"
mkdir -p "$work/png"
frames=$("$plan" frames "$moves") || fail "chess_e2e_plan frames $moves"
"$plan" moves "$frames" > "$work/expected.txt" || fail "chess_e2e_plan moves $frames"
[ "$(wc -l < "$work/expected.txt")" -eq "$moves" ] || fail "the plan for $frames frames is not $moves moves"
printf '%%YAML:1.0\n---\nsource:\n  spec: "sim"\n  sim:\n    scenario: "chess"\n    rate: 1\n    max_frames: %s\n' \
  "$frames" > "$work/daemon.yaml"

# A hang guard, not a timing assertion: the test stops it long before.
"$chess" --lcm-url "$url&recv_buf_size=4194304" --png-dir "$work/png" --seconds 280 \
  > "$work/moves.txt" 2> "$work/chess.log" &
chess_pid=$!
await_listening "$work/chess.log" "$chess_pid" fingertrack-chess

# A second renderer, as scripts use it: it ends by itself after the moves it was asked for.
"$chess" --moves "$moves" --seconds 280 > "$work/counted.txt" 2> "$work/counted.log" &
counted_pid=$!
await_listening "$work/counted.log" "$counted_pid" "fingertrack-chess --moves"

echo "fingertrackd: $frames frames of the simulated chess scenario at real time over $url"
rc=0
"$fingertrackd" --config "$work/daemon.yaml" --quiet 2> "$work/daemon.log" || rc=$?
[ "$rc" = 0 ] || { cat "$work/daemon.log" >&2; fail "fingertrackd exited with $rc"; }

# Everything the daemon sent is on this host's loopback; give the subscriber a moment to drain.
sleep 1
kill -TERM "$chess_pid"
rc=0
wait "$chess_pid" || rc=$?
chess_pid=""
cat "$work/chess.log"
[ "$rc" = 0 ] || fail "fingertrack-chess exited with $rc on SIGTERM"

# The last release went out more than a second before the daemon ended (the run stops halfway
# to the next grab), and a second has passed since: --moves must have ended it, with exit code 0.
if kill -0 "$counted_pid" 2>/dev/null; then
  cat "$work/counted.log" >&2
  fail "fingertrack-chess --moves $moves still runs after the daemon sent its moves"
fi
rc=0
wait "$counted_pid" || rc=$?
counted_pid=""
[ "$rc" = 0 ] || { cat "$work/counted.log" >&2; fail "fingertrack-chess --moves $moves exited with $rc"; }
cmp -s "$work/expected.txt" "$work/counted.txt" || fail "fingertrack-chess --moves $moves printed $(tr '\n' ' ' < "$work/counted.txt")"

echo "expected: $(tr '\n' ' ' < "$work/expected.txt")"
echo "printed:  $(tr '\n' ' ' < "$work/moves.txt")"
cmp -s "$work/expected.txt" "$work/moves.txt" || fail "fingertrack-chess did not print exactly the scripted moves"
i=0
while read -r move; do
  i=$((i + 1))
  png=$(printf '%s/png/move_%03d_%s.png' "$work" "$i" "$move")
  [ -s "$png" ] || fail "no $png"
done < "$work/expected.txt"
[ "$(ls "$work/png" | wc -l)" -eq "$moves" ] || fail "--png-dir holds $(ls "$work/png" | wc -l) files, not $moves"
echo "chess_e2e: passed"
