#!/usr/bin/env bash
# Load test (docs/RELIABILITY.md): one fmpc-server on a fresh SQLite file, fmpc-bench with
# CLIENTS concurrent clients (default 64) mixing Ingest, Predict and OptimizeMove for SECONDS
# (default 60) after a warm-up, the server's resident memory sampled every second; then an
# overload run against the same data with one-job queues.
#
#   deploy/load.sh [SECONDS] [CLIENTS]
#
# Checks (exit non-zero when one fails):
#   mixed run:  no failed call at all, no call outliving its deadline (late_calls = 0),
#               RSS growth from the end of the warm-up to the end < 10 %;
#   overload:   every failed call is RESOURCE_EXHAUSTED, some calls still succeed, none late,
#               health SERVING afterwards; the server exits 0 on SIGTERM.
# Before the mixed run the historian is pre-filled by FMPC_LOAD_PREFILL (s, default 30) of
# batched ingest, so that the measured window starts, like a server that has run for a while,
# with SQLite's page caches full (the writer's cache_size is 64 MiB and fills with new pages as
# the database grows: without the pre-fill, RSS climbs with the ingested volume for minutes).
# Environment: FMPC_BUILD_DIR (default build/), FMPC_LOAD_WARMUP (s, default 10),
# FMPC_LOAD_SKIP_BUILD=1, FMPC_LOAD_MIX (ingest:predict:optimize weights, default 1:1:1),
# FMPC_LOAD_WINDOW_FROM_REQUEST=1 (Predict/OptimizeMove send a synthetic steady window instead of
# reading the historian). Raw JSON lines and the RSS samples go to out/load/.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
seconds="${1:-60}"
clients="${2:-64}"
warmup="${FMPC_LOAD_WARMUP:-10}"
prefill="${FMPC_LOAD_PREFILL:-30}"
mix="${FMPC_LOAD_MIX:-1:1:1}"
window_flag=()
[ "${FMPC_LOAD_WINDOW_FROM_REQUEST:-0}" = 1 ] && window_flag=(--window-from-request)
out="$root/out/load"

if [ "${FMPC_LOAD_SKIP_BUILD:-0}" != 1 ]; then
  cmake --build "$build" -j2 --target fmpc-server fmpc-bench
fi
for bin in "$server_bin" "$bench_bin"; do
  [ -x "$bin" ] || { echo "load.sh: $bin was not built" >&2; exit 1; }
done
mkdir -p "$out"
rm -f "$out"/*.json "$out"/*.rss "$out"/*.log
make_tmp_with_server_cleanup load
sampler_pid=""
cleanup() {
  [ -n "$sampler_pid" ] && kill "$sampler_pid" 2>/dev/null || true
  stop_server_and_remove_tmp
}
trap cleanup EXIT
failures=0
fail() { echo "load.sh: FAIL $*" >&2; failures=$((failures + 1)); }

# start_server CONFIG LOG: starts fmpc-server, sets server_pid and addr.
start_server() {
  "$server_bin" --config "$1" >"$2" 2>&1 &
  server_pid=$!
  port="$(serving_port "$2" "$server_pid" 300)"
  if [ -z "$port" ]; then
    kill -0 "$server_pid" 2>/dev/null || { cat "$2" >&2; echo "load.sh: server died" >&2; exit 1; }
    echo "load.sh: server did not start" >&2
    exit 1
  fi
  addr="127.0.0.1:$port"
}
stop_server() {
  kill -TERM "$server_pid"
  local code=0
  wait "$server_pid" || code=$?
  server_pid=""
  [ "$code" -eq 0 ] || fail "server exited $code on SIGTERM"
}
json_field() { python3 -c "import json,sys; d=json.loads(sys.stdin.readline()); print(eval('d'+sys.argv[1]))" "$1"; }

cat >"$tmp/mixed.toml" <<EOF
db = "$tmp/load.db"
listen = "127.0.0.1:0"
log_level = "info"
EOF
cat >"$tmp/overload.toml" <<EOF
db = "$tmp/load.db"
listen = "127.0.0.1:0"
log_level = "info"
[queues]
solves = 2
storage = 2
EOF

# --- mixed load ----------------------------------------------------------------------------
start_server "$tmp/mixed.toml" "$out/server-mixed.log"
echo "load.sh: server pid $server_pid at $addr; $clients clients, mix $mix ${window_flag[*]}, ${warmup} s warm-up + ${seconds} s, load $(cut -d' ' -f1 /proc/loadavg)"
( while kill -0 "$server_pid" 2>/dev/null; do
    echo "$(date +%s.%N) $(awk '/VmRSS/ {print $2}' "/proc/$server_pid/status" 2>/dev/null)"
    sleep 1
  done ) >"$out/mixed.rss" &
sampler_pid=$!
if [ "$prefill" != 0 ]; then
  "$bench_bin" --server "$addr" --rpc ingest --clients 4 --batch 1000 --seconds "$prefill" \
    --warmup 0 --timeout-ms 10000 --json >"$out/prefill.json" 2>"$out/prefill.err" ||
    fail "pre-fill: fmpc-bench exited $?: $(cat "$out/prefill.err")"
  echo "load.sh: pre-filled the historian: $(json_field "['samples']" <"$out/prefill.json") samples" \
    "in ${prefill} s, RSS $(awk '/VmRSS/ {print $2}' "/proc/$server_pid/status") kB"
fi
bench_start=$(date +%s.%N)
set +e
"$bench_bin" --server "$addr" --prepare-model load_plant --rpc mix --mix "$mix" \
  --model load_plant "${window_flag[@]}" --clients "$clients" --seconds "$seconds" \
  --warmup "$warmup" --batch 100 --timeout-ms 10000 --json >"$out/mixed.json" 2>"$out/mixed.err"
bench_code=$?
set -e
kill "$sampler_pid" 2>/dev/null || true
sampler_pid=""
cat "$out/mixed.json"
[ "$bench_code" -eq 0 ] || fail "mixed run: fmpc-bench exited $bench_code: $(cat "$out/mixed.err")"
errors="$(json_field "['errors']" <"$out/mixed.json")"
late="$(json_field "['late_calls']" <"$out/mixed.json")"
[ "$errors" = 0 ] || fail "mixed run: $errors failed calls"
[ "$late" = 0 ] || fail "mixed run: $late calls outlived their deadline"
# RSS: the sample nearest the end of the warm-up (+ the fixture's time) vs the last one.
rss_report="$(python3 - "$out/mixed.rss" "$bench_start" "$warmup" "$seconds" <<'EOF'
import sys
path, start, warmup, seconds = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
rows = [(float(t), int(k)) for t, k in (l.split() for l in open(path) if len(l.split()) == 2)]
end = rows[-1][0]
base_t = end - seconds  # the measured window ends with the run; it began `seconds` earlier
base = min(rows, key=lambda r: abs(r[0] - base_t))[1]
last = rows[-1][1]
peak = max(k for _, k in rows)
print(f"{base} {last} {peak} {100.0 * (last - base) / base:.1f}")
EOF
)"
read -r rss_base rss_last rss_peak rss_growth <<<"$rss_report"
echo "load.sh: RSS after warm-up ${rss_base} kB, at the end ${rss_last} kB (peak ${rss_peak} kB): growth ${rss_growth} %"
python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) < 10.0 else 1)" "$rss_growth" ||
  fail "RSS grew ${rss_growth} % (>= 10 %)"
stop_server

# --- overload ------------------------------------------------------------------------------
start_server "$tmp/overload.toml" "$out/server-overload.log"
set +e
"$bench_bin" --server "$addr" --rpc mix --mix 1:2:2 --model load_plant "${window_flag[@]}" \
  --clients "$clients" \
  --seconds 10 --warmup 0 --batch 100 --timeout-ms 5000 --json >"$out/overload.json" \
  2>"$out/overload.err"
set -e
cat "$out/overload.json"
codes="$(json_field "['errors_by_code']" <"$out/overload.json")"
calls="$(json_field "['calls']" <"$out/overload.json")"
late="$(json_field "['late_calls']" <"$out/overload.json")"
python3 -c "import sys,ast; c=ast.literal_eval(sys.argv[1]); sys.exit(0 if set(c) <= {'RESOURCE_EXHAUSTED'} else 1)" "$codes" ||
  fail "overload: unexpected codes $codes"
[ "$calls" != 0 ] || fail "overload: no call succeeded"
[ "$late" = 0 ] || fail "overload: $late calls outlived their deadline"
"$bench_bin" --server "$addr" --rpc health --clients 1 --seconds 0.5 --warmup 0 --json \
  >"$out/after-overload.json" 2>/dev/null || fail "overload: server not healthy afterwards"
stop_server

echo
echo "load.sh: mixed $clients clients ${seconds} s: $(json_field "['rps']" <"$out/mixed.json") calls/s," \
  "p50 $(json_field "['p50_us']" <"$out/mixed.json") us, p99 $(json_field "['p99_us']" <"$out/mixed.json") us;" \
  "per RPC p99: $(json_field "['by_rpc']" <"$out/mixed.json")"
echo "load.sh: overload: errors by code $codes, $calls OK calls"
if [ "$failures" -ne 0 ]; then
  echo "load.sh: $failures check(s) failed" >&2
  exit 1
fi
echo "load.sh: every check held"
