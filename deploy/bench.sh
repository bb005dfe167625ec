#!/usr/bin/env bash
# Runs the benchmark suite and writes its raw outputs to out/bench/ (docs/BENCHMARKS.md):
#   1. builds (deploy/build.sh) unless FMPC_BENCH_SKIP_BUILD=1;
#   2. the in-process Google Benchmark programs that exist, each with a short --benchmark_min_time;
#   3. fmpc-server on a temporary SQLite file on a loopback port, and fmpc-bench against it:
#      health (1 and 8 clients), ingest (1 and 4 clients), predict/optimize when a model with
#      an active rule set could be prepared (CSTR identification run via fmpc-plant + fmpc), and
#      FMPC_BENCH_LOOPS (200) closed loops for FMPC_BENCH_LOOPS_SECONDS (60);
#   4. a summary table on stdout, also written between the markers in docs/BENCHMARKS.md, and
#      the targets of docs/DESIGN.md §9 as ratios measured in this one run, written between the markers
#      of docs/PERFORMANCE.md (FMPC_BENCH_NO_DOCS=1 leaves the docs alone).
# Environment: FMPC_BUILD_DIR (default build/), FMPC_BENCH_OUT (default out/bench/),
# FMPC_BENCH_MIN_TIME (Google Benchmark seconds per case, default 0.05),
# FMPC_BENCH_SECONDS (fmpc-bench measured seconds per run, default 3), FMPC_BENCH_WARMUP (1).
# Exit status: non-zero when the server cannot start or a run reports errors; skipped steps
# (a program that was not built, no model) are reported, not failures.
# `deploy/bench.sh --store postgresql` runs instead the stores side by side (deploy/bench_stores.sh).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
if [ "${1:-}" = "--store" ]; then
  case "${2:-}" in
    postgresql)
      if [ "${FMPC_BENCH_SKIP_BUILD:-0}" != 1 ]; then "$root/deploy/build.sh"; fi
      exec "$root/deploy/bench_stores.sh"
      ;;
    sqlite) shift 2 ;;
    *) echo "usage: deploy/bench.sh [--store sqlite|postgresql]" >&2; exit 2 ;;
  esac
fi
out="${FMPC_BENCH_OUT:-$root/out/bench}"
min_time="${FMPC_BENCH_MIN_TIME:-0.05}"
seconds="${FMPC_BENCH_SECONDS:-3}"
warmup="${FMPC_BENCH_WARMUP:-1}"

if [ "${FMPC_BENCH_SKIP_BUILD:-0}" != 1 ]; then
  FMPC_BUILD_DIR="$build" "$root/deploy/build.sh"
fi
mkdir -p "$out"
rm -f "$out"/*.json "$out"/*.txt "$out"/*.log "$out"/*.out "$out"/*.server_cpu "$out"/summary.md
make_tmp_with_server_cleanup bench
failures=0
note() { echo "bench.sh: $*" | tee -a "$out/notes.txt" >&2; }
loadavg() { cut -d' ' -f1 /proc/loadavg; }

# --- 2. in-process Google Benchmark programs -------------------------------------------------
for rel in bench/core/fmpc_rules_bench bench/core/fmpc_fractal_bench bench/core/fmpc_nmpc_bench \
           bench/plants/fmpc_plants_bench bench/storage/fmpc_storage_bench; do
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
if [ ! -x "$server_bin" ] || [ ! -x "$bench_bin" ]; then
  note "skip gRPC runs: need $server_bin and $bench_bin"
else
  # Info level: the bound port is read from the "event=serving port=N" line.
  "$server_bin" --db "$tmp/bench.db" --listen 127.0.0.1:0 --log-level info \
    2>"$out/server.log" &
  server_pid=$!
  port="$(serving_port "$out/server.log" "$server_pid")"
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

  # Models for predict/optimize: the CSTR identification run of the quick start (A_i = 1.00,
  # 4000 APRBS samples around 420 K, streamed by `fmpc-plant identify`), rebuilt twice from the
  # same samples: "cstr" with the Fig. 7 fractal tuning (deploy/models/cstr.toml) and "cstr_r1",
  # the same spec answered by the raw rules R1 (PREDICTOR_VARIANT_RAW), so that OptimizeMove with
  # S and with R1 run at the same horizon, on the same window, in the same run.
  model=""
  raw_model=""
  plant_bin="$build/plants/fmpc-plant"
  cli_bin="$build/client/fmpc"
  spec="$root/deploy/models/cstr.toml"
  if [ -x "$plant_bin" ] && [ -x "$cli_bin" ] && [ -f "$spec" ]; then
    # The raw rules take no context options (the server refuses them there).
    sed -e 's/^name = "cstr"/name = "cstr_r1"/' \
        -e 's/^predictor = .*/predictor = "PREDICTOR_VARIANT_RAW"/' \
        -e '/^context_band = /d' -e '/^context_filter = /d' -e '/^neighbors = /d' \
        "$spec" >"$tmp/cstr_r1.toml"
    # "cstr_sqp": the same spec solved by the SQP solver instead of the served default.
    sed -e 's/^name = "cstr"/name = "cstr_sqp"/' \
        -e '/^\[nmpc\]$/a solver = "MOVE_SOLVER_SQP"' \
        "$spec" >"$tmp/cstr_sqp.toml"
    if "$plant_bin" identify --plant cstr --server "$addr" --disturbance 1.0 --samples 4000 \
          --center 420 --amplitude 15 >"$out/prepare_model.log" 2>&1 &&
       "$cli_bin" --server "$addr" model create --spec "$spec" >>"$out/prepare_model.log" 2>&1 &&
       "$cli_bin" --server "$addr" model create --spec "$tmp/cstr_r1.toml" \
          >>"$out/prepare_model.log" 2>&1 &&
       "$cli_bin" --server "$addr" --timeout 600 rules rebuild cstr --force >>"$out/prepare_model.log" 2>&1 &&
       "$cli_bin" --server "$addr" --timeout 600 rules rebuild cstr_r1 --force \
          >>"$out/prepare_model.log" 2>&1 &&
       "$cli_bin" --server "$addr" model create --spec "$tmp/cstr_sqp.toml" \
          >>"$out/prepare_model.log" 2>&1 &&
       "$cli_bin" --server "$addr" --timeout 600 rules rebuild cstr_sqp --force \
          >>"$out/prepare_model.log" 2>&1; then
      model=cstr
      raw_model=cstr_r1
      "$cli_bin" --server "$addr" --json rules stats cstr >"$out/rules_stats.json" 2>>"$out/prepare_model.log" ||
        note "rules stats failed ($(tail -1 "$out/prepare_model.log"))"
    else
      note "skip predict/optimize: model preparation failed ($(tail -1 "$out/prepare_model.log"))"
    fi
  else
    note "skip predict/optimize: need $plant_bin, $cli_bin and $spec to prepare a model"
  fi

  run_bench health_c1 --rpc health --clients 1
  if [ -n "$model" ]; then
    # Same run as health_c1: docs/DESIGN.md §9 compares predict's p50 with the empty call's.
    run_bench predict_c1 --rpc predict --model "$model" --clients 1
    run_bench predict_window_c1 --rpc predict --model "$model" --clients 1 --window-from-request
    # Predict throughput against clients (the scaling table of docs/DESIGN.md §9).
    for c in 4 16 64; do
      run_bench "predict_c$c" --rpc predict --model "$model" --clients "$c"
    done
    run_bench optimize_c1 --rpc optimize --model "$model" --clients 1
    run_bench optimize_r1_c1 --rpc optimize --model "$raw_model" --clients 1
    run_bench optimize_sqp_c1 --rpc optimize --model cstr_sqp --clients 1
    # fmpc-bench repeats one window and one set point, which is not what a controller asks:
    # the Fig. 7 closed loop through the server (fmpc-plant run as the DCS) gives the round
    # trips of real windows, for S and for R1, each on its own loop.
    for m in "$model" "$raw_model" cstr_sqp; do
      echo "bench.sh: fmpc-plant run fig7 nmpc --model $m (load $(loadavg))" >&2
      if ! "$plant_bin" run --plant cstr --scenario fig7 --controller nmpc --model "$m" \
          --server "$addr" >"$out/closed_loop_$m.txt" 2>&1; then
        note "FAIL closed loop with $m: $(tail -1 "$out/closed_loop_$m.txt")"
        failures=$((failures + 1))
      fi
    done
  fi
  # Plant scale: M closed loops, one model each, one Ingest and one OptimizeMove per second.
  loops_models="${FMPC_BENCH_LOOPS:-200}"
  loops_seconds="${FMPC_BENCH_LOOPS_SECONDS:-60}"
  echo "bench.sh: fmpc-bench --rpc loops --models $loops_models --period-ms 1000 --seconds" \
    "$loops_seconds (load $(loadavg))" >&2
  if ! "$bench_bin" --server "$addr" --rpc loops --models "$loops_models" --period-ms 1000 \
      --seconds "$loops_seconds" --warmup 5 >"$out/loops.out" 2>"$out/loops.log"; then
    note "FAIL fmpc-bench loops: $(tail -1 "$out/loops.log")"
    failures=$((failures + 1))
  fi
  # Predict on a model with the server's defaults (one the loops prepared), beside the CSTR's
  # fractal χ: how much of a Predict is the predictor's own arithmetic.
  run_bench health_c1_again --rpc health --clients 1
  run_bench predict_default_c1 --rpc predict --model fmpc_bench.loop.0 --clients 1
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
# The targets of docs/DESIGN.md §9 as ratios, each from this one run (docs/PERFORMANCE.md).
python3 - "$out" >"$out/targets.md" <<'EOF2'
import json, os, sys
out = sys.argv[1]

def grpc(label):
    try:
        with open(os.path.join(out, label + ".json")) as f:
            return json.loads(f.readline())
    except (OSError, ValueError):
        return None

def gbench(program, prefix):
    try:
        with open(os.path.join(out, program + ".json")) as f:
            data = json.load(f)
    except (OSError, ValueError):
        return []
    return [b for b in data.get("benchmarks", [])
            if b["name"].startswith(prefix) and b.get("run_type") != "aggregate"
            and not b.get("error_occurred")]

def ms(b, key="real_time"):
    scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b.get("time_unit", "ns")]
    return b[key] * scale

rows = []
def row(what, target, measured, ok):
    status = "—" if ok is None else ("met" if ok else "**missed**")
    rows.append(f"| {what} | {target} | {measured} | {status} |")

h, p = grpc("health_c1"), grpc("predict_c1")
if h and p and h["p50_us"] > 0:
    r = p["p50_us"] / h["p50_us"]
    row("Predict p50 / empty unary call p50, SISO CSTR with the fractal χ (1 client)", "≤ 1.5×",
        f"{p['p50_us']} µs / {h['p50_us']} µs = {r:.2f}×", r <= 1.5)
h2, pd = grpc("health_c1_again"), grpc("predict_default_c1")
if h2 and pd and h2["p50_us"] > 0:
    r = pd["p50_us"] / h2["p50_us"]
    row("Predict p50 / empty unary call p50, a model with the server's defaults (first-order "
        "plant, 1 client)", "≤ 1.5×", f"{pd['p50_us']} µs / {h2['p50_us']} µs = {r:.2f}×", r <= 1.5)
o, o1 = grpc("optimize_c1"), grpc("optimize_r1_c1")
if o:
    row("OptimizeMove SISO CSTR, N0 = 10, S, over gRPC, fmpc-bench (one window repeated)", "p50 < 2 ms",
        f"p50 {o['p50_us'] / 1000:.2f} ms, p99 {o['p99_us'] / 1000:.2f} ms", o["p50_us"] < 2000)
if o and o1 and o["p50_us"] > 0:
    r = o1["p50_us"] / o["p50_us"]
    row("OptimizeMove with R1 / with S, fmpc-bench, same horizon and window", "≥ 10×",
        f"{o1['p50_us'] / 1000:.2f} ms / {o['p50_us'] / 1000:.2f} ms = {r:.2f}×", r >= 10)
def closed_loop(model):
    try:
        with open(os.path.join(out, f"closed_loop_{model}.txt")) as f:
            line = f.read().strip().splitlines()[-1]
        kv = dict(x.split("=", 1) for x in line.split() if "=" in x)
        return {k: float(kv[k]) for k in ("iae", "optimize_p50_ms", "optimize_max_ms") if k in kv}
    except (OSError, ValueError, IndexError):
        return None
cs, cr = closed_loop("cstr"), closed_loop("cstr_r1")
if cs and "optimize_p50_ms" in cs:
    row("OptimizeMove SISO CSTR, N0 = 10, S, over gRPC, Fig. 7 closed loop (round trip)",
        "p50 < 2 ms", f"p50 {cs['optimize_p50_ms']:.2f} ms, max {cs.get('optimize_max_ms', 0):.1f} ms, "
        f"loop IAE {cs.get('iae', float('nan')):.3f}", cs["optimize_p50_ms"] < 2)
if cs and cr and cs.get("optimize_p50_ms", 0) > 0 and "optimize_p50_ms" in cr:
    r = cr["optimize_p50_ms"] / cs["optimize_p50_ms"]
    row("OptimizeMove with R1 / with S over gRPC, each on its own Fig. 7 loop", "≥ 10×",
        f"{cr['optimize_p50_ms']:.2f} ms / {cs['optimize_p50_ms']:.2f} ms = {r:.1f}× "
        f"(R1 loop IAE {cr.get('iae', float('nan')):.2f})", r >= 10)
cq = closed_loop("cstr_sqp")
if cq and "optimize_p50_ms" in cq:
    row("OptimizeMove SISO CSTR, S with the SQP solver (nmpc.solver), over gRPC, Fig. 7 closed loop",
        "p50 < 2 ms", f"p50 {cq['optimize_p50_ms']:.2f} ms, max {cq.get('optimize_max_ms', 0):.1f} ms, "
        f"loop IAE {cq.get('iae', float('nan')):.3f}", cq["optimize_p50_ms"] < 2)
    if cr and "optimize_p50_ms" in cr and cq["optimize_p50_ms"] > 0:
        r = cr["optimize_p50_ms"] / cq["optimize_p50_ms"]
        row("OptimizeMove with R1 / with S (SQP) over gRPC, each on its own Fig. 7 loop", "≥ 10×",
            f"{cr['optimize_p50_ms']:.2f} ms / {cq['optimize_p50_ms']:.2f} ms = {r:.1f}×", r >= 10)
oq = grpc("optimize_sqp_c1")
if oq:
    row("OptimizeMove SISO CSTR, S with the SQP solver, fmpc-bench (one window repeated)",
        "p50 < 2 ms", f"p50 {oq['p50_us'] / 1000:.2f} ms, p99 {oq['p99_us'] / 1000:.2f} ms",
        oq["p50_us"] < 2000)
ing = grpc("ingest_c4") or grpc("ingest_c1")
# The raw baseline: batched multi-row INSERTs into the same schema (WITHOUT ROWID), the same
# batch per transaction as fmpc-bench's (10,000 samples), the same disk, this run.
raw = {b["name"]: b for b in gbench("fmpc_storage_bench", "BM_RawInsert")
       if "items_per_second" in b and "without_rowid:1" in b["name"]}
if ing and "samples_per_s" in ing:
    same = raw.get("BM_RawInsert/batch:10000/without_rowid:1/rows_per_stmt:64/process_time/real_time")
    text = f"{ing['samples_per_s']:,.0f} samples/s over gRPC ({ing['clients']} cl., 10,000 per call)"
    ratio = None
    if same:
        ratio = ing["samples_per_s"] / same["items_per_second"]
        text += (f"; raw 64-row INSERT, same schema, 10,000 per transaction: "
                 f"{same['items_per_second']:,.0f}/s = {ratio:.2f}×")
    if raw:
        best = max(raw.values(), key=lambda b: b["items_per_second"])
        text += f" (raw best, {best['name'].split('/process_time')[0]}: {best['items_per_second']:,.0f}/s)"
    row("Ingest, batched stream, durable (synchronous = FULL)",
        "≥ 0.6× raw batched INSERT, same schema and batch", text,
        None if ratio is None else ratio >= 0.6)
try:
    with open(os.path.join(out, "loops.out")) as f:
        lp = json.loads(f.readline())
    limit_ms = lp["p99_limit_fraction"] * lp["period_ms"]
    row(f"closed loops on one server, {lp['models']} models, one move per {lp['period_ms']} ms each "
        f"(fmpc-bench --rpc loops, {lp['seconds']:.0f} s)",
        f"≥ 200 loops, p99 move ≤ {limit_ms:.0f} ms, no missed period",
        f"move p50 {lp['move_p50_us'] / 1000:.2f} ms, p99 {lp['move_p99_us'] / 1000:.1f} ms; "
        f"{lp['missed']} of {lp['samples']} periods missed",
        lp["held"] and lp["models"] >= 200)
except (OSError, ValueError, KeyError):
    pass
try:
    with open(os.path.join(out, "rules_stats.json")) as f:
        st = json.load(f)
    rm = float(st.get("rMemoryBytes", st.get("r_memory_bytes", 0)))
    sm = float(st.get("sMemoryBytes", st.get("s_memory_bytes", 0)))
    rc = st.get("rawRuleCount", st.get("raw_rule_count", "?"))
    sc = st.get("fractalRuleCount", st.get("fractal_rule_count", "?"))
    if sm > 0:
        row("memory S vs R, SISO CSTR (the served model)", "≥ 50×",
            f"{rm:,.0f} B ({rc} rules) / {sm:,.0f} B ({sc} representatives) = {rm / sm:.1f}×",
            rm / sm >= 50)
except (OSError, ValueError):
    pass
def cpu_ms(b):
    return ms(b, "cpu_time")

# "On one core": τ is single-threaded, so its CPU time is the figure; the wall time is shown
# beside it because on a shared machine it also holds the time spent waiting for a core.
for b in gbench("fmpc_fractal_bench", "BM_Tau/1000000"):
    row(f"τ on 10⁶ rules ({b['name']}), CPU of its one thread", "< 1 s",
        f"{cpu_ms(b) / 1000:.3f} s CPU (wall {ms(b) / 1000:.3f} s)", cpu_ms(b) < 1000)
for b in gbench("fmpc_plants_bench", "BM_ColumnSimulation"):
    if "sim_min_per_s" in b:
        f = b["sim_min_per_s"] * 60
        row(f"column simulation ({b['name']}, {b.get('label', '')})", "≥ 1000× real time",
            f"{f:,.0f}×", f >= 1000)
print("| target (docs/DESIGN.md §9) | target | measured in this run | status |")
print("|---|---|---|---|")
print("\n".join(rows))
scaling = [(c, grpc(f"predict_c{c}")) for c in (1, 4, 16, 64)]
scaling = [(c, r) for c, r in scaling if r]
if scaling:
    print()
    print("| Predict clients | p50 µs | p99 µs | calls/s | errors |")
    print("|---|---|---|---|---|")
    for c, r in scaling:
        print(f"| {c} | {r['p50_us']} | {r['p99_us']} | {r['rps']:,.0f} | {r['errors']} |")
EOF2
machine="$(nproc) CPU(s), load average $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%Y-%m-%dT%H:%MZ)"
echo
echo "Machine: $machine"
cat "$out/targets.md"
echo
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
perf="$root/docs/PERFORMANCE.md"
if [ "${FMPC_BENCH_NO_DOCS:-0}" != 1 ] && grep -q '<!-- BEGIN deploy/bench.sh -->' "$perf"; then
  {
    sed -n '1,/<!-- BEGIN deploy\/bench.sh -->/p' "$perf"
    echo
    echo "Generated by \`deploy/bench.sh\` — $(uname -m), $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $machine."
    echo
    cat "$out/targets.md"
    echo
    echo "Every program's raw table: docs/BENCHMARKS.md and \`$out\`."
    echo
    sed -n '/<!-- END deploy\/bench.sh -->/,$p' "$perf"
  } >"$tmp/perf.md"
  cp "$tmp/perf.md" "$perf"
  echo "bench.sh: targets written to docs/PERFORMANCE.md" >&2
fi
exit $((failures > 0))
