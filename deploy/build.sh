#!/usr/bin/env bash
# Configures and builds fractal-mpc into build/ (or $FMPC_BUILD_DIR). Extra arguments go to cmake.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${FMPC_BUILD_DIR:-$root/build}"
type="${FMPC_BUILD_TYPE:-RelWithDebInfo}"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE="$type" "$@"
cmake --build "$build" -j "${FMPC_JOBS:-$(nproc)}"
