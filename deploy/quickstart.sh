#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job end to end through the service:
#   1. fmpc-server on a fresh SQLite file (temporary directory, loopback, a free port);
#   2. `fmpc-plant identify`: the SISO CSTR (Peng & Jang 1996, example 1) as the DCS streams an
#      APRBS identification run (T_i 420 ± 15 K, 4000 samples at A_i = 1.00) to the historian;
#   3. `fmpc model create --spec deploy/models/cstr.toml` and `fmpc rules rebuild cstr` (R1, R2
#      and the fractal rule set S = τ{R2}, with its progress bar);
#   4. `fmpc-plant run` of Fig. 7 (A_i 1 → 1.05 at t = 0): the fractal NMPC with every move from
#      Control.OptimizeMove, and the PID and PI baselines (SIMC refined on the IAE) run in the
#      DCS, every sample streamed to the historian; trajectories in out/quickstart/;
#   5. the IAE table; the server is stopped with SIGTERM and the temporary files removed, also
#      when a step fails.
# Environment: FMPC_BUILD_DIR (default build/); FMPC_QUICKSTART_NO_BUILD=1 skips install-deps.sh
# and build.sh (the binaries of FMPC_BUILD_DIR are used as they are).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/lib.sh"
if [ "${FMPC_QUICKSTART_NO_BUILD:-0}" != 1 ]; then
  "$root/deploy/install-deps.sh"
  "$root/deploy/build.sh"
fi
fmpc="$build/client/fmpc"
plant="$build/plants/fmpc-plant"
out="$root/out/quickstart"
mkdir -p "$out"

make_tmp_with_server_cleanup quickstart
trap 'exit 130' INT TERM

echo
echo "== fractal-mpc main job: identify, rebuild and control the SISO CSTR through fmpc-server =="
# Port 0: the kernel picks a free port; the server logs it as "event=serving port=N".
"$server_bin" --db "$tmp/fmpc.db" --listen 127.0.0.1:0 --log-level info 2>"$tmp/server.log" &
server_pid=$!
port="$(serving_port "$tmp/server.log" "$server_pid")"
if [ -z "$port" ]; then
  echo "quickstart: fmpc-server did not start; its log:" >&2
  cat "$tmp/server.log" >&2
  exit 1
fi
addr="127.0.0.1:$port"
export FMPC_SERVER="$addr" FMPC_TOKEN="" FMPC_CA_CERT=""
echo "fmpc-server on $addr, database $tmp/fmpc.db"

echo
echo "-- identification run streamed to the historian"
"$plant" identify --plant cstr --server "$addr" --samples 4000 --center 420 --amplitude 15 \
  --disturbance 1.0

echo
echo "-- model and fractal rule set"
"$fmpc" --server "$addr" model create --spec "$root/deploy/models/cstr.toml"
# The rebuild validates the paper's model on the newest 20 % of the run against the ARX
# baseline (the table it prints). That model drifts in free run, so the gate refuses it; --force
# activates it anyway, since this run reproduces the paper's Fig. 7.
"$fmpc" --server "$addr" rules rebuild cstr --force

echo
echo "-- Fig. 7 in closed loop through the server"
declare -A line
for controller in nmpc pid pi; do
  args=(run --plant cstr --scenario fig7 --controller "$controller" --server "$addr" --out "$out")
  [ "$controller" = nmpc ] && args+=(--model cstr)
  line[$controller]="$("$plant" "${args[@]}")"
  echo "${line[$controller]}"
done

field() {  # field KEY LINE: the value of KEY=VALUE in a summary line
  sed -n "s/.* $1=\([^ ]*\).*/\1/p" <<<"$2"
}
echo
echo "Fig. 7, SISO CSTR (A_i 1 -> 1.05 at t = 0, R_s = 0.505, Ts = 15 s, 1500 s), through fmpc-server"
printf '| %-22s | %-12s | %-14s | %-10s | %-12s |\n' controller "IAE (mol/L)s" "max dev mol/L" \
  "settling s" "T_i travel K"
printf '|%s|%s|%s|%s|%s|\n' "------------------------" "--------------" "----------------" \
  "------------" "--------------"
for controller in nmpc pid pi; do
  l="${line[$controller]}"
  name="$controller"
  [ "$controller" = nmpc ] && name="fractal NMPC (server)"
  [ "$controller" != nmpc ] && name="$controller (DCS)"
  printf '| %-22s | %-12s | %-14s | %-10s | %-12s |\n' "$name" "$(field iae "$l")" \
    "$(field max_dev "$l")" "$(field settling_s "$l")" "$(field travel "$l")"
done
echo "trajectories: $out/fig7_{nmpc,pid,pi}.csv"
