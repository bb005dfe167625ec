#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/) with clang, ASan and UBSan into build-fuzz/ (or
# $FMPC_FUZZ_BUILD_DIR) and runs each for a bounded time.
#
#   deploy/fuzz.sh [SECONDS] [NAME...]     SECONDS per target (default 60); NAME e.g. csv_samples
#
# Each target starts from its committed seeds (fuzz/corpus/NAME/, read only) plus what earlier
# runs found (build-fuzz/fuzz-out/NAME/corpus/). A crash, leak, UBSan report, timeout (> 10 s on
# one input) or out-of-memory (> 2 GB) fails the run; the input is saved under
# build-fuzz/fuzz-out/NAME/artifacts/ and is replayed with
#   build-fuzz/fuzz/fuzz_NAME FILE
# Exit status 0 only if every target ran its time without a finding.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
seconds="${1:-60}"
if [ $# -gt 0 ]; then shift; fi
case "$seconds" in
  '' | *[!0-9]*)
    echo "usage: deploy/fuzz.sh [SECONDS] [NAME...]" >&2
    exit 2
    ;;
esac
all=(raw_rule_set_blob fractal_rule_set_blob predict_request optimize_move_request ingest_batch
  csv_samples grpc_request)
if [ $# -gt 0 ]; then names=("$@"); else names=("${all[@]}"); fi
build="${FMPC_FUZZ_BUILD_DIR:-$root/build-fuzz}"
jobs="${FMPC_JOBS:-$(nproc)}"

"$root/deploy/install-deps.sh"
# Warnings are not errors here: the project's -Werror set is tuned for GCC, this build is clang's.
CC="${FMPC_FUZZ_CC:-clang}" CXX="${FMPC_FUZZ_CXX:-clang++}" \
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DFMPC_SANITIZE=address -DFMPC_FUZZ=ON -DFMPC_WERROR=OFF -DFMPC_BUILD_TESTS=OFF \
  -DFMPC_BUILD_BENCH=OFF
cmake --build "$build" -j "$jobs" --target "${names[@]/#/fuzz_}"

export ASAN_OPTIONS="halt_on_error=1:detect_leaks=1:strict_string_checks=1"
export LSAN_OPTIONS="suppressions=$root/deploy/sanitizers/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:suppressions=$root/deploy/sanitizers/ubsan.supp"

failed=()
for name in "${names[@]}"; do
  out="$build/fuzz-out/$name"
  mkdir -p "$out/corpus" "$out/artifacts"
  echo "deploy/fuzz.sh: === $name for ${seconds} s ==="
  if "$build/fuzz/fuzz_$name" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="$out/artifacts/" \
    "$out/corpus" "$root/fuzz/corpus/$name" >"$out/log" 2>&1; then
    grep -E "^(stat::number_of_executed_units|stat::peak_rss_mb)|Done [0-9]+ runs" "$out/log" || true
    echo "deploy/fuzz.sh: $name: no finding ($(find "$out/corpus" -type f | wc -l) inputs in its corpus)"
  else
    tail -n 60 "$out/log"
    echo "deploy/fuzz.sh: $name: FINDING, see $out/log and $out/artifacts/" >&2
    failed+=("$name")
  fi
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "deploy/fuzz.sh: findings in: ${failed[*]}" >&2
  exit 1
fi
echo "deploy/fuzz.sh: all ${#names[@]} targets ran ${seconds} s each without a finding"
