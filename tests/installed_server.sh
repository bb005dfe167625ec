# Sourced by the install tests: waiting for an installed fmpc-server started in the background
# and stopping it. Each expects $server_pid (the server), $stage/server.log (its output) and a
# `fail MESSAGE` function of the sourcing script.

# Waits up to 30 s for the server's event=serving line; prints the gRPC port it logged.
wait_until_serving() {
  for _ in $(seq 1 300); do
    grep -q 'event=serving port=' "$stage/server.log" && break
    kill -0 "$server_pid" 2> /dev/null ||
      fail "the installed server exited: $(tail -3 "$stage/server.log")"
    sleep 0.1
  done
  grep -q 'event=serving port=' "$stage/server.log" ||
    fail "the installed server did not start: $(tail -3 "$stage/server.log")"
  sed -n 's/.*event=serving port=\([0-9]*\).*/\1/p' "$stage/server.log" | head -1
}

# SIGTERM, and the drain must end with exit 0.
drain_server() {
  kill -TERM "$server_pid"
  local status=0
  wait "$server_pid" || status=$?
  server_pid=""
  [ "$status" -eq 0 ] || fail "SIGTERM: exit $status, not 0: $(tail -3 "$stage/server.log")"
}
