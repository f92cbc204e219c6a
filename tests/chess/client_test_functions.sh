# Shell functions of the LCM client end-to-end tests (chess_e2e_run.sh, and
# tests/viewer/viewer_e2e_run.sh): source it with `. .../client_test_functions.sh`.

fail() {
  echo "FAILED: $*" >&2
  exit 1
}

# await_listening LOG PID NAME: waits until the client PID wrote its "listening" line into LOG,
# i.e. it is subscribed; fails when it exits first (30 s hang guard).
await_listening() {
  tries=0
  until grep -q "listening" "$1"; do
    kill -0 "$2" 2>/dev/null || { cat "$1" >&2; fail "$3 exited before subscribing"; }
    tries=$((tries + 1))
    [ "$tries" -lt 600 ] || { cat "$1" >&2; fail "$3 did not subscribe within 30 s"; }
    sleep 0.05
  done
}
