# shellcheck shell=bash
# Sourced by the deploy scripts that run fmpc-server (bench.sh, bench_stores.sh, load.sh,
# quickstart.sh): where the checkout and its build are, and waiting for and stopping the server.
# Sets root (the checkout), build (FMPC_BUILD_DIR, default build/), server_bin and bench_bin.
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${FMPC_BUILD_DIR:-$root/build}"
server_bin="$build/server/fmpc-server"
bench_bin="$build/bench/server/fmpc-bench"

# serving_port LOG PID [TENTHS]: prints the port of the "event=serving port=N" line that
# fmpc-server (at log level info) writes to LOG; prints nothing when PID exits first or when
# TENTHS tenths of a second (default 600) pass without it.
serving_port() {
  local log="$1" pid="$2" tenths="${3:-600}" port=""
  for _ in $(seq 1 "$tenths"); do
    port="$(sed -n 's/.*event=serving port=\([0-9]*\).*/\1/p' "$log" | head -1)"
    [ -n "$port" ] && break
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.1
  done
  echo "$port"
}

# stop_quietly PID: SIGTERM and wait, for the EXIT traps: a PID that is already gone is fine.
stop_quietly() {
  kill -TERM "$1" 2>/dev/null || true
  wait "$1" 2>/dev/null || true
}

# make_tmp_with_server_cleanup NAME: sets tmp to a new folder /tmp/fmpc_NAME.XXXXXX and
# server_pid to empty; on exit the server the script then starts as $server_pid is stopped and
# $tmp removed (stop_server_and_remove_tmp, for a script's own EXIT trap to call).
make_tmp_with_server_cleanup() {
  tmp="$(mktemp -d "/tmp/fmpc_$1.XXXXXX")"
  server_pid=""
  trap stop_server_and_remove_tmp EXIT
}
stop_server_and_remove_tmp() {
  [ -z "$server_pid" ] || stop_quietly "$server_pid"
  rm -rf "$tmp"
}
