#!/usr/bin/env bash
# Runs the benchmark suite and writes its raw outputs to out/bench/ (docs/BENCHMARKS.md):
#   1. builds (deploy/build.sh) unless FMPC_BENCH_SKIP_BUILD=1;
#   2. the in-process Google Benchmark programs that exist, each with a short --benchmark_min_time;
#   3. fmpc-server on a temporary SQLite file on a loopback port, and fmpc-bench against it:
#      health (1 and 8 clients), ingest (1 and 4 clients), and predict/optimize when a model with
#      an active rule set could be prepared (CSTR identification run via fmpc-plant + fmpc);
#   4. a summary table on stdout, also written between the markers in docs/BENCHMARKS.md
#      (FMPC_BENCH_NO_DOCS=1 leaves the docs alone).
# Environment: FMPC_BUILD_DIR (default build/), FMPC_BENCH_OUT (default out/bench/),
# FMPC_BENCH_MIN_TIME (Google Benchmark seconds per case, default 0.05),
# FMPC_BENCH_SECONDS (fmpc-bench measured seconds per run, default 3), FMPC_BENCH_WARMUP (1).
# Exit status: non-zero when the server cannot start or a run reports errors; skipped steps
# (a program that was not built, no model) are reported, not failures.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${FMPC_BUILD_DIR:-$root/build}"
out="${FMPC_BENCH_OUT:-$root/out/bench}"
min_time="${FMPC_BENCH_MIN_TIME:-0.05}"
seconds="${FMPC_BENCH_SECONDS:-3}"
warmup="${FMPC_BENCH_WARMUP:-1}"

if [ "${FMPC_BENCH_SKIP_BUILD:-0}" != 1 ]; then
  FMPC_BUILD_DIR="$build" "$root/deploy/build.sh"
fi
mkdir -p "$out"
rm -f "$out"/*.json "$out"/*.txt "$out"/*.log "$out"/*.server_cpu "$out"/summary.md
tmp="$(mktemp -d /tmp/fmpc_bench.XXXXXX)"
server_pid=""
cleanup() {
  if [ -n "$server_pid" ]; then
    kill -TERM "$server_pid" 2>/dev/null || true
    wait "$server_pid" 2>/dev/null || true
  fi
  rm -rf "$tmp"
}
trap cleanup EXIT
failures=0
note() { echo "bench.sh: $*" | tee -a "$out/notes.txt" >&2; }
loadavg() { cut -d' ' -f1 /proc/loadavg; }

# --- 2. in-process Google Benchmark programs -------------------------------------------------
for rel in bench/core/fmpc_rules_bench bench/core/fmpc_fractal_bench bench/core/fmpc_nmpc_bench \
           bench/plants/fmpc_plants_bench tests/storage/fmpc_storage_bench; do
  bin="$build/$rel"
  name="$(basename "$rel")"
  if [ ! -x "$bin" ]; then
    note "skip $name: $bin was not built"
    continue
  fi
  echo "bench.sh: $name (min_time $min_time s, load $(loadavg))" >&2
  if ! timeout 150 "$bin" --benchmark_min_time="$min_time" \
      --benchmark_out="$out/$name.json" --benchmark_out_format=json >"$out/$name.txt" 2>&1; then
    note "FAIL $name (exit code; see $out/$name.txt)"
    failures=$((failures + 1))
  fi
done

# --- 3. fmpc-server and fmpc-bench -----------------------------------------------------------
server_bin="$build/server/fmpc-server"
bench_bin="$build/bench/server/fmpc-bench"
if [ ! -x "$server_bin" ] || [ ! -x "$bench_bin" ]; then
  note "skip gRPC runs: need $server_bin and $bench_bin"
else
  # Info level: the bound port is read from the "event=serving port=N" line.
  "$server_bin" --db "$tmp/bench.db" --listen 127.0.0.1:0 --log-level info \
    2>"$out/server.log" &
  server_pid=$!
  port=""
  for _ in $(seq 1 600); do
    port="$(sed -n 's/.*event=serving port=\([0-9]*\).*/\1/p' "$out/server.log" | head -1)"
    [ -n "$port" ] && break
    kill -0 "$server_pid" 2>/dev/null || break
    sleep 0.1
  done
  if [ -z "$port" ]; then
    note "FAIL fmpc-server did not start; log:"
    cat "$out/server.log" >&2
    exit 1
  fi
  addr="127.0.0.1:$port"
  echo "bench.sh: fmpc-server on $addr" >&2
  export FMPC_TOKEN="" FMPC_CA_CERT=""

  run_bench() {  # run_bench LABEL ARGS...: one fmpc-bench --json line into out/bench/LABEL.json
    local label="$1"
    shift
    echo "bench.sh: fmpc-bench $* (load $(loadavg))" >&2
    # Server CPU over the run (user + system clock ticks): on a shared machine the wall rates
    # swing with the load; CPU per call does not.
    local before after start_ns end_ns
    before=$(awk '{print $14 + $15}' "/proc/$server_pid/stat")
    start_ns=$(date +%s%N)
    if ! "$bench_bin" --server "$addr" --seconds "$seconds" --warmup "$warmup" --json "$@" \
        >"$out/$label.json" 2>"$out/$label.log"; then
      note "FAIL fmpc-bench $label: $(tail -1 "$out/$label.log")"
      failures=$((failures + 1))
    fi
    end_ns=$(date +%s%N)
    after=$(awk '{print $14 + $15}' "/proc/$server_pid/stat")
    echo "$(( after - before )) $(getconf CLK_TCK) $(( (end_ns - start_ns) / 1000 ))" \
      >"$out/$label.server_cpu"
  }

  # Model for predict/optimize: the CSTR identification run (DESIGN §8), ingested through the
  # server and rebuilt into an active rule set. Every step is optional: a missing tool skips it.
  model=""
  plant_bin="$build/plants/fmpc-plant"
  cli_bin="$build/client/fmpc"
  if [ -x "$plant_bin" ] && [ -x "$cli_bin" ]; then
    if "$plant_bin" simulate --plant cstr --scenario ident_cstr --controller none \
        --out "$tmp/ident" >"$out/prepare_model.log" 2>&1; then
      # Segment 0 (A_i = 1.0, the build condition of DESIGN §8; 2000 samples at Ts = 15 s) as
      # historian samples starting 24 h ago; its newest samples form the window.
      csv="$(find "$tmp/ident" -name '*segment0*.csv' | head -1)"
      base_us=$(( $(date +%s) * 1000000 - 24 * 3600 * 1000000 ))
      awk -F, -v base="$base_us" '
        NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
        { ts = sprintf("%.0f", base + $col["t"] * 1e6)
          print "R," ts "," $col["R_measured"]; print "T_i," ts "," $col["T_i"] }' \
        "$csv" >"$tmp/ident_samples.csv"
      if "$cli_bin" --server "$addr" ingest --csv "$tmp/ident_samples.csv" \
            >>"$out/prepare_model.log" 2>&1 &&
         "$cli_bin" --server "$addr" model create --name bench_cstr \
            --output R:0.40:0.56:mol/L --input T_i:400:450:K --ts 15 --n 3 --m 3 \
            >>"$out/prepare_model.log" 2>&1 &&
         "$cli_bin" --server "$addr" --timeout 600 rules rebuild bench_cstr \
            >>"$out/prepare_model.log" 2>&1; then
        model=bench_cstr
      else
        note "skip predict/optimize: model preparation failed ($(tail -1 "$out/prepare_model.log"))"
      fi
    else
      note "skip predict/optimize: fmpc-plant simulate failed ($(tail -1 "$out/prepare_model.log"))"
    fi
  else
    note "skip predict/optimize: need $plant_bin and $cli_bin to prepare a model"
  fi

  run_bench health_c1 --rpc health --clients 1
  if [ -n "$model" ]; then
    # Same run as health_c1: DESIGN §7 compares predict's p50 with the empty call's.
    run_bench predict_c1 --rpc predict --model "$model" --clients 1
    run_bench predict_window_c1 --rpc predict --model "$model" --clients 1 --window-from-request
    run_bench optimize_c1 --rpc optimize --model "$model" --clients 1
  fi
  run_bench health_c8 --rpc health --clients 8
  run_bench health_c8_shared --rpc health --clients 8 --channels shared
  run_bench ingest_c1 --rpc ingest --clients 1
  run_bench ingest_c4 --rpc ingest --clients 4
fi

# --- 4. summary ------------------------------------------------------------------------------
summary="$out/summary.md"
if ! command -v python3 >/dev/null; then
  note "no python3: raw outputs are in $out, no summary table"
  exit $((failures > 0))
fi
python3 - "$out" >"$summary" <<'EOF'
import json, os, sys
out = sys.argv[1]
print("| run | p50 µs | p90 µs | p99 µs | calls/s | samples/s | errors | load avg | server cores busy | server CPU µs/call |")
print("|---|---|---|---|---|---|---|---|---|---|")
for name in sorted(os.listdir(out)):
    if not name.endswith(".json") or name.startswith("fmpc_"):
        continue
    try:
        with open(os.path.join(out, name)) as f:
            r = json.loads(f.readline())
    except (ValueError, OSError):
        print(f"| {name[:-5]} | — | — | — | — | — | failed | — |")
        continue
    sps = f"{r['samples_per_s']:,.0f}" if "samples_per_s" in r else ""
    cores = per_call = "—"
    try:
        # Ticks over the whole process run (warm-up included) / its wall time: the server's
        # average busy cores; per call assumes the warm-up ran at the measured rate.
        with open(os.path.join(out, name[:-5] + ".server_cpu")) as f:
            ticks, hz, wall_us = (float(x) for x in f.read().split())
        busy = ticks / hz / (wall_us / 1e6)
        cores = f"{busy:.2f}"
        if r["rps"] > 0:
            per_call = f"{busy / r['rps'] * 1e6:,.0f}"
    except (OSError, ValueError):
        pass
    print(f"| {name[:-5]} ({r['rpc']}, {r['clients']} cl.) | {r['p50_us']} | {r['p90_us']} | "
          f"{r['p99_us']} | {r['rps']:,.0f} | {sps} | {r['errors']} | {r['load_avg_1m']:.1f} | "
          f"{cores} | {per_call} |")
rows = []
for name in sorted(os.listdir(out)):
    if not (name.startswith("fmpc_") and name.endswith(".json")):
        continue
    try:
        with open(os.path.join(out, name)) as f:
            data = json.load(f)
    except (ValueError, OSError):
        rows.append(f"| {name[:-5]}: no JSON output | | |")
        continue
    for b in data.get("benchmarks", []):
        if b.get("run_type") == "aggregate":
            continue
        unit = b.get("time_unit", "ns")
        rows.append(f"| {name[:-5]}/{b['name']} | {b['real_time']:.4g} {unit} | "
                    f"{b['cpu_time']:.4g} {unit} |")
if rows:
    print()
    print("| Google Benchmark case | real time | cpu time |")
    print("|---|---|---|")
    print("\n".join(rows))
EOF
machine="$(nproc) CPU(s), load average $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%Y-%m-%dT%H:%MZ)"
echo
echo "Machine: $machine"
cat "$summary"
[ -f "$out/notes.txt" ] && cat "$out/notes.txt"

doc="$root/docs/BENCHMARKS.md"
if [ "${FMPC_BENCH_NO_DOCS:-0}" != 1 ] && grep -q '<!-- BEGIN deploy/bench.sh -->' "$doc"; then
  {
    sed -n '1,/<!-- BEGIN deploy\/bench.sh -->/p' "$doc"
    echo
    echo "Generated by \`deploy/bench.sh\` — $machine; fmpc-bench ${seconds} s per run after"
    echo "${warmup} s warm-up, Google Benchmark min_time ${min_time} s."
    echo
    cat "$summary"
    if [ -f "$out/notes.txt" ]; then
      echo
      sed 's/^/- /' "$out/notes.txt"
    fi
    echo
    sed -n '/<!-- END deploy\/bench.sh -->/,$p' "$doc"
  } >"$tmp/doc.md"
  cp "$tmp/doc.md" "$doc"
  echo "bench.sh: tables written to docs/BENCHMARKS.md" >&2
fi
exit $((failures > 0))
