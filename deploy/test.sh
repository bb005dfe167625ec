#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test through ctest.
#
#   deploy/test.sh                     normal build in build/ (or $FMPC_BUILD_DIR), whole suite
#   deploy/test.sh --sanitize=address  ASan + UBSan build in build-asan/, whole suite
#   deploy/test.sh --sanitize=thread   TSan build in build-tsan/, suite minus label tsan_slow
#   deploy/test.sh --ci                the normal suite, then the ASan+UBSan one (by hand)
#   deploy/test.sh --lint              the style checks only: deploy/lint.sh --thread-safety --tidy
#
# Sanitizer runs use the suppression files in deploy/sanitizers/ (third-party code only; see the
# comment on each entry) and stop at the first report. docs/SANITIZERS_AND_FUZZING.md explains
# the choices and the measured times.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

usage() {
  echo "usage: deploy/test.sh [--sanitize=address|thread] [--ci] [--lint]" >&2
  exit 2
}

sanitize=""
ci=0
for arg in "$@"; do
  case "$arg" in
    --sanitize=address | --sanitize=thread) sanitize="${arg#--sanitize=}" ;;
    --ci) ci=1 ;;
    --lint) exec bash "$root/deploy/lint.sh" --thread-safety --tidy ;;
    -h | --help) usage ;;
    *)
      echo "deploy/test.sh: unknown argument '$arg'" >&2
      usage
      ;;
  esac
done
if [ "$ci" -eq 1 ] && [ -n "$sanitize" ]; then
  echo "deploy/test.sh: --ci already runs the normal and the address suites" >&2
  usage
fi

jobs="${FMPC_JOBS:-$(nproc)}"
supp="$root/deploy/sanitizers"

# run_suite MODE: builds (MODE = normal, address or thread) and runs ctest in that build.
run_suite() {
  local mode="$1" build
  local -a cmake_args=() ctest_args=()
  case "$mode" in
    normal)
      build="${FMPC_BUILD_DIR:-$root/build}"
      ;;
    address)
      build="$root/build-asan"
      # Benchmark programs are not run by ctest (bench/server's tests still build: they need only
      # FMPC_BUILD_TESTS).
      cmake_args=(-DFMPC_SANITIZE=address -DFMPC_BUILD_BENCH=OFF)
      export ASAN_OPTIONS="halt_on_error=1:detect_leaks=1:strict_string_checks=1:check_initialization_order=1:strict_init_order=1:detect_stack_use_after_return=1"
      export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
      export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:suppressions=$supp/ubsan.supp"
      ;;
    thread)
      build="$root/build-tsan"
      cmake_args=(-DFMPC_SANITIZE=thread -DFMPC_BUILD_BENCH=OFF)
      # tsan_slow: tests whose work is single-threaded number crunching that TSan slows ~10x
      # without adding a thread to check (the label is set, with its reason, next to the test).
      ctest_args=(-LE tsan_slow)
      export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$supp/tsan.supp:print_suppressions=0"
      ;;
  esac
  echo "deploy/test.sh: === $mode suite in $build ==="
  local start=$SECONDS cpu0 cpu1 cpu2
  cpu0=$(children_cpu_s)
  FMPC_BUILD_DIR="$build" "$root/deploy/build.sh" "${cmake_args[@]}"
  local built=$SECONDS
  cpu1=$(children_cpu_s)
  (cd "$build" && ctest --output-on-failure -j "$jobs" --timeout 600 "${ctest_args[@]}")
  cpu2=$(children_cpu_s)
  echo "deploy/test.sh: $mode suite passed (build $((built - start)) s wall, $((cpu1 - cpu0)) s CPU;" \
    "tests $((SECONDS - built)) s wall, $((cpu2 - cpu1)) s CPU; load $(cut -d' ' -f1-3 /proc/loadavg))"
}

# children_cpu_s: user + system CPU seconds of this shell's finished children so far
# (/proc/PID/stat fields 16 and 17, in clock ticks), so the run reports CPU beside wall time.
children_cpu_s() {
  local -a f
  read -r -a f <"/proc/$$/stat"
  # The command name (field 2) has no spaces here (bash), so the fields split cleanly.
  echo $(((f[15] + f[16]) / $(getconf CLK_TCK)))
}

# start_postgres: a private PostgreSQL cluster for the PostgreSQL suites (PgStore.*, Replicas.*),
# stopped and removed when this script exits. Without PostgreSQL those suites skip, saying so.
start_postgres() {
  local dir url
  dir="$(mktemp -d /tmp/fmpc-pg.XXXXXX)"
  if url="$("$root/deploy/pg_cluster.sh" start "$dir")"; then
    export FMPC_TEST_POSTGRES_URL="$url"
    trap '"$root/deploy/pg_cluster.sh" stop "'"$dir"'" || true; rm -rf "'"$dir"'"' EXIT
    echo "deploy/test.sh: PostgreSQL test cluster at $url"
  else
    rm -rf "$dir"
    echo "deploy/test.sh: no PostgreSQL cluster could be started: the PostgreSQL suites will skip"
  fi
}

"$root/deploy/install-deps.sh"
if [ -z "${FMPC_TEST_POSTGRES_URL:-}" ]; then start_postgres; fi
if [ "$ci" -eq 1 ]; then
  run_suite normal
  run_suite address
elif [ -n "$sanitize" ]; then
  run_suite "$sanitize"
else
  run_suite normal
fi
