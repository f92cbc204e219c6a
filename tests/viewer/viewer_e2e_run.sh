#!/bin/sh
# fingertrack-view end to end (issue 6): fingertrackd replays a rendered chess scenario in real
# time with debug images on, over udpm multicast; fingertrack-view, subscribed before the daemon
# starts, draws in a real X window (xvfb-run, Qt's xcb platform) and writes --screenshot after
# three complete debug image sets, and so does a second one on Qt's offscreen platform;
# viewer_e2e_check finds the overlays of both where the truth says.
#   netns_run.sh viewer_e2e_run.sh FINGERTRACKD FINGERTRACK_VIEW VIEWER_E2E_CHECK REPLAY TMPDIR
# Runs inside a private network namespace (tests/publish/netns_run.sh). Needs xvfb-run (package
# xvfb) and fails when it is missing. Every process it starts is killed on the way out, and its
# work directory removed.
set -eu
if [ "$#" -ne 5 ] || [ "${FT_NETNS:-}" != 1 ]; then
  echo "FAILED: usage: netns_run.sh viewer_e2e_run.sh FINGERTRACKD FINGERTRACK_VIEW VIEWER_E2E_CHECK REPLAY TMPDIR" >&2
  exit 2
fi
fingertrackd=$1 view=$2 checker=$3 replay=$4
work=$5/viewer_e2e_$$
downsample=4
url='udpm://239.255.76.67:7667?ttl=0'

view_pid="" offscreen_pid=""
cleanup() {
  # The viewer runs in a session of its own (xvfb-run, Xvfb and the viewer): end all of it.
  if [ -n "$view_pid" ]; then kill -TERM -- "-$view_pid" 2>/dev/null || true; wait "$view_pid" 2>/dev/null || true; fi
  if [ -n "$offscreen_pid" ]; then kill "$offscreen_pid" 2>/dev/null || true; wait "$offscreen_pid" 2>/dev/null || true; fi
  rm -rf "$work"
}
trap cleanup EXIT
trap 'exit 130' INT TERM HUP
. "$(dirname "$0")/../chess/client_test_functions.sh"

command -v xvfb-run > /dev/null || fail "xvfb-run not found (install the Debian package xvfb)"
[ -s "$replay/truth.csv" ] || fail "no replay in $replay (fixture viewer_e2e_render)"
rm -rf "$work"
mkdir -p "$work"
printf '%%YAML:1.0\n---\nlcm:\n  debug_image_rate_hz: 10\n  debug_image_downsample: %s\n' "$downsample" > "$work/daemon.yaml"

# --seconds is a hang guard, not a timing assertion.
QT_QPA_PLATFORM=xcb setsid xvfb-run -a -s "-screen 0 1600x900x24" \
  "$view" --lcm-url "$url&recv_buf_size=4194304" --calibration "$replay/calibration.yaml" \
  --screenshot "$work/screenshot.png" --images 3 --seconds 120 > "$work/view.log" 2>&1 &
view_pid=$!
await_listening "$work/view.log" "$view_pid" fingertrack-view

# The same without any display: Qt's offscreen platform.
QT_QPA_PLATFORM=offscreen "$view" --lcm-url "$url&recv_buf_size=4194304" --calibration "$replay/calibration.yaml" \
  --screenshot "$work/offscreen.png" --images 3 --seconds 120 > "$work/offscreen.log" 2>&1 &
offscreen_pid=$!
await_listening "$work/offscreen.log" "$offscreen_pid" "the offscreen fingertrack-view"

echo "fingertrackd: $replay at --rate 1, debug images at 10 Hz, downsample $downsample, over $url"
rc=0
"$fingertrackd" --source "replay:$replay" --config "$work/daemon.yaml" --rate 1 --quiet 2> "$work/daemon.log" || rc=$?
[ "$rc" = 0 ] || { cat "$work/daemon.log" >&2; fail "fingertrackd exited with $rc"; }

# check_screenshot PID LOG PNG NAME: the viewer PID exits 0 by itself, says in LOG which frame
# it drew into PNG, and PNG shows that frame's truth.
check_screenshot() {
  rc=0
  wait "$1" || rc=$?
  cat "$2"
  [ "$rc" = 0 ] || fail "$4 exited with $rc"
  frame=$(sed -n 's/.*wrote .* frame \([0-9][0-9]*\)).*/\1/p' "$2")
  [ -n "$frame" ] || fail "$4 did not say which frame it drew"
  "$checker" "$3" "$replay" "$frame" "$downsample" || fail "the screenshot of $4 does not show the truth"
}
check_screenshot "$view_pid" "$work/view.log" "$work/screenshot.png" "fingertrack-view under Xvfb"
view_pid=""
check_screenshot "$offscreen_pid" "$work/offscreen.log" "$work/offscreen.png" "fingertrack-view offscreen"
offscreen_pid=""
# FT_VIEWER_SCREENSHOT_COPY=FILE keeps the Xvfb screenshot (the work directory is removed).
if [ -n "${FT_VIEWER_SCREENSHOT_COPY:-}" ]; then cp "$work/screenshot.png" "$FT_VIEWER_SCREENSHOT_COPY"; fi
echo "viewer_e2e: passed"
