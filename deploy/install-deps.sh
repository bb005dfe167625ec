#!/usr/bin/env bash
# Installs every Debian package fractal-mpc needs to build, test and run.
# Non-interactive and idempotent: apt is only touched when something is missing.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config git
  libeigen3-dev
  libgrpc++-dev libgrpc-dev protobuf-compiler-grpc libprotobuf-dev protobuf-compiler
  libabsl-dev
  coinor-libipopt-dev
  libsundials-dev
  libsqlite3-dev sqlite3
  libpq-dev postgresql
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  libcli11-dev libspdlog-dev libnanoflann-dev libtomlplusplus-dev libcivetweb-dev
  nlohmann-json3-dev
  gnuplot-nox openssl curl
  python3 python3-grpcio python3-protobuf
  python3-pip python3-setuptools python3-wheel python3-venv
  clang libclang-rt-14-dev clang-format clang-tidy
  chromium
)
if [ -n "${FMPC_EXTRA_PACKAGES:-}" ]; then
  # shellcheck disable=SC2206
  PACKAGES+=(${FMPC_EXTRA_PACKAGES})
fi

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q 'install ok installed'; then
    missing+=("$p")
  fi
done

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q "${missing[@]}"
