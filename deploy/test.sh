#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test through ctest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/deploy/install-deps.sh"
"$root/deploy/build.sh"
build="${FMPC_BUILD_DIR:-$root/build}"
cd "$build"
ctest --output-on-failure -j "${FMPC_JOBS:-$(nproc)}" --timeout 600
