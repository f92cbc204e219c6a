# Sourced by the end-to-end test scripts (sh): every process a script adds to $pids is killed on
# the way out and its work directory $work removed (kept when FT_KEEP_WORK=1, to look into a
# failure); forget PID once it was waited for; fail prints FAILED and exits 1.
pids=""
cleanup() {
  for pid in $pids; do kill "$pid" 2>/dev/null || true; done
  for pid in $pids; do wait "$pid" 2>/dev/null || true; done
  [ "${FT_KEEP_WORK:-}" = 1 ] || rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 130' INT TERM HUP

# A process that was waited for is no longer ours to kill.
forget() {
  pids=$(echo " $pids " | sed "s/ $1 / /")
}
fail() {
  echo "FAILED: $*" >&2
  exit 1
}
