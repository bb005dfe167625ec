#!/usr/bin/env bash
# The stores side by side in one run (docs/PERFORMANCE.md, "Stores"): Ingest samples/s and
# Predict / OptimizeMove latency with SQLite, with PostgreSQL and one replica, and with
# PostgreSQL and two replicas loaded together. Run as `deploy/bench.sh --store postgresql`.
#
# A private PostgreSQL cluster is started in a temporary folder (deploy/pg_cluster.sh) with the
# server's durability settings (fsync on), and removed at the end. Every server gets the model
# fmpc-bench prepares (bench/server/bench_fixture.h). Raw JSON lines go to out/bench/stores/.
# Environment: FMPC_BUILD_DIR (build/), FMPC_BENCH_OUT (out/bench/), FMPC_BENCH_SECONDS (5).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
out="${FMPC_BENCH_OUT:-$root/out/bench}/stores"
seconds="${FMPC_BENCH_SECONDS:-5}"
for b in "$server_bin" "$bench_bin"; do
  [ -x "$b" ] || { echo "bench_stores.sh: $b was not built" >&2; exit 1; }
done
mkdir -p "$out"
rm -f "$out"/*.json "$out"/*.log
tmp="$(mktemp -d /tmp/fmpc_bench_stores.XXXXXX)"
pg="$(mktemp -d /tmp/fmpc_bench_pg.XXXXXX)"  # its own folder: the cluster's owner must enter it
pids=()
cleanup() {
  for p in "${pids[@]}"; do stop_quietly "$p"; done
  if [ -f "$pg/port" ]; then "$root/deploy/pg_cluster.sh" stop "$pg" || true; fi
  rm -rf "$tmp" "$pg"
}
trap cleanup EXIT

url="$(FMPC_PG_FSYNC=on "$root/deploy/pg_cluster.sh" start "$pg")"
base="${url%/postgres}"
for db in one two; do psql -q "$url" -c "CREATE DATABASE bench_$db"; done

# start_server NAME DB: starts fmpc-server on DB (a path or URL) and sets $port.
start_server() {
  local name="$1" db="$2"
  "$server_bin" --db "$db" --listen 127.0.0.1:0 --log-level info --replica-name "$name" \
    2>"$out/server_$name.log" &
  pids+=("$!")
  port="$(serving_port "$out/server_$name.log" "$!")"
  [ -n "$port" ] && return 0
  echo "bench_stores.sh: fmpc-server $name did not start" >&2
  cat "$out/server_$name.log" >&2
  exit 1
}

# bench LABEL PORT ARGS...: one fmpc-bench --json line into $out/LABEL.json.
bench() {
  local label="$1" p="$2"
  shift 2
  "$bench_bin" --server "127.0.0.1:$p" --seconds "$seconds" --warmup 1 --json "$@" \
    >"$out/$label.json" 2>"$out/$label.log"
}

# prepare PORT: the model "bench" (ingested, created, rebuilt) on that server.
prepare() {
  "$bench_bin" --server "127.0.0.1:$1" --rpc health --seconds 0.2 --warmup 0 \
    --prepare-model bench >"$out/prepare_$1.log" 2>&1
}

# The three measurements on one server: ingest with 4 clients, predict and optimize with 1.
measure_one() {
  local label="$1" p="$2"
  prepare "$p"
  bench "${label}_ingest" "$p" --rpc ingest --clients 4
  bench "${label}_predict" "$p" --rpc predict --model bench --clients 1
  bench "${label}_optimize" "$p" --rpc optimize --model bench --clients 1
}

start_server sqlite "$tmp/bench.db"
measure_one sqlite "$port"
start_server pg_a "$base/bench_one"
measure_one pg1 "$port"
# Two replicas on one database, loaded at the same time: each gets half the ingest clients and
# its own predict / optimize client.
start_server pg_b "$base/bench_two"
pa="$port"
start_server pg_c "$base/bench_two"
pb="$port"
prepare "$pa"
sleep 1  # the other replica picks the model up within its refresh period
for rpc in ingest predict optimize; do
  args=(--rpc "$rpc" --clients 1)
  [ "$rpc" = ingest ] && args=(--rpc ingest --clients 2)
  [ "$rpc" = ingest ] || args+=(--model bench)
  bench "pg2_${rpc}_a" "$pa" "${args[@]}" &
  first=$!
  bench "pg2_${rpc}_b" "$pb" "${args[@]}"
  wait "$first"
done

python3 - "$out" <<'PY'
import json, os, sys
out = sys.argv[1]
def get(label):
    try:
        with open(os.path.join(out, label + ".json")) as f:
            return json.loads(f.readline())
    except (OSError, ValueError):
        return None
def sps(r): return f"{r['samples_per_s']:,.0f}" if r else "failed"
def p50(r): return f"{r['p50_us']:,}" if r else "failed"
print("| store | ingest samples/s | predict p50 µs | optimize p50 µs | errors |")
print("|---|---|---|---|---|")
for label, name in (("sqlite", "SQLite"), ("pg1", "PostgreSQL, one replica")):
    rs = [get(f"{label}_{k}") for k in ("ingest", "predict", "optimize")]
    errors = sum(r["errors"] for r in rs if r)
    print(f"| {name} | {sps(rs[0])} | {p50(rs[1])} | {p50(rs[2])} | {errors} |")
ia, ib = get("pg2_ingest_a"), get("pg2_ingest_b")
total = f"{ia['samples_per_s'] + ib['samples_per_s']:,.0f}" if ia and ib else "failed"
pa, pb = get("pg2_predict_a"), get("pg2_predict_b")
oa, ob = get("pg2_optimize_a"), get("pg2_optimize_b")
errors = sum(r["errors"] for r in (ia, ib, pa, pb, oa, ob) if r)
print(f"| PostgreSQL, two replicas together (sum; A / B) | {total} ({sps(ia)} / {sps(ib)}) | "
      f"{p50(pa)} / {p50(pb)} | {p50(oa)} / {p50(ob)} | {errors} |")
PY
