#!/usr/bin/env bash
# Long-run fault injection (docs/RELIABILITY.md): kill -9 of fmpc-server at random points of
# ingest, rule-set rebuild, activation and WAL checkpoint, and power loss (the server over the
# storage-fault shim, tests/server/fault_vfs.h, losing every unsynced write at the kill), TRIALS
# times each (default 20), plus the disk-full, I/O-error, locked-file and read-only-file checks,
# the SIGTERM drain and the acknowledged-samples-survive-kill test. Each trial checks
# integrity_check = ok, every acknowledged sample present with its value, no half-stored batch,
# and that the active rule set decodes and serves.
#
#   deploy/faults.sh [TRIALS]
#
# Environment: FMPC_BUILD_DIR (default build/), FMPC_FAULT_SEED (replay a run's kill moments;
# default: the clock, printed), FMPC_FAULTS_SKIP_BUILD=1 to use the binaries as they are.
# Output: one "FAULTS scenario=..." line per scenario and a summary; the gtest XML reports go to
# out/faults/. Exit status: non-zero when any trial failed.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${FMPC_BUILD_DIR:-$root/build}"
trials="${1:-20}"
out="$root/out/faults"
case "$trials" in
  ''|*[!0-9]*|0) echo "faults.sh: TRIALS must be a positive integer, got '$trials'" >&2; exit 2 ;;
esac

if [ "${FMPC_FAULTS_SKIP_BUILD:-0}" != 1 ]; then
  cmake --build "$build" -j2 --target fmpc-server fmpc-server-fault-vfs fmpc_server_fault_test \
    fmpc_server_lifecycle_test
fi
for bin in "$build/server/fmpc-server" "$build/tests/server/fmpc-server-fault-vfs" \
           "$build/tests/server/fmpc_server_fault_test" \
           "$build/tests/server/fmpc_server_lifecycle_test"; do
  [ -x "$bin" ] || { echo "faults.sh: $bin was not built" >&2; exit 1; }
done
mkdir -p "$out"
seed="${FMPC_FAULT_SEED:-$(date +%s)}"
echo "faults.sh: $trials trials per scenario, FMPC_FAULT_SEED=$seed, load $(cut -d' ' -f1 /proc/loadavg)"

status=0
start=$(date +%s)
FMPC_FAULT_TRIALS="$trials" FMPC_FAULT_SEED="$seed" \
  "$build/tests/server/fmpc_server_fault_test" --gtest_output="xml:$out/fault_test.xml" \
  | tee "$out/fault_test.txt" || status=1
"$build/tests/server/fmpc_server_lifecycle_test" --gtest_output="xml:$out/lifecycle_test.xml" \
  | tee "$out/lifecycle_test.txt" || status=1
end=$(date +%s)

echo
echo "faults.sh: summary ($((end - start)) s)"
grep -h '^FAULTS ' "$out/fault_test.txt" || true
grep -hE '^\[ +(OK|FAILED) +\]' "$out/fault_test.txt" "$out/lifecycle_test.txt" || true
if [ "$status" -ne 0 ]; then
  echo "faults.sh: FAILED (replay with FMPC_FAULT_SEED=$seed deploy/faults.sh $trials)" >&2
else
  echo "faults.sh: every trial held"
fi
exit "$status"
