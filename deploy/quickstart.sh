#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job.
#
# Main job (until the service flow of the service issue replaces it): build the raw rule set R
# and the fractal rule set S from a simulated identification run of the SISO CSTR (Peng & Jang
# 1996, example 1), then print |R|, |S|, the fractal dimension D, the bytes of each and the
# 10-step prediction error of every predictor on design (A_i = 1.00) and off design (A_i = 1.05).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$root/deploy/install-deps.sh"
"$root/deploy/build.sh"
build="${FMPC_BUILD_DIR:-$root/build}"
echo
echo "== fractal-mpc main job: rule sets R and S of the SISO CSTR =="
"$build/bench/core/fmpc_fractal_accuracy"
