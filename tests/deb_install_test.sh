#!/usr/bin/env bash
# Install.DebInstallsAndServes: `cpack -G DEB` of this build, installed with `dpkg -i` on this
# machine. The package's unit passes `systemd-analyze verify` and runs the installed binary; the
# installed server starts from the unit's command line as the unit's user, with token files owned
# as the README says (fmpc, 0600), answers health, and drains on SIGTERM; then the package is
# purged and the machine left as it was found.
#
#   tests/deb_install_test.sh BUILD_DIR
# Needs root (dpkg -i); exits 77 (skipped, with the reason) without it or when fractal-mpc, the
# fmpc user or /etc/fmpc is already on this machine (a real installation is never touched).
set -euo pipefail
build="$1"
skip() { echo "deb_install_test: skipped: $*"; exit 77; }
# shellcheck source=tests/installed_server.sh
source "$(dirname "${BASH_SOURCE[0]}")/installed_server.sh"
fail() { echo "deb_install_test: $*" >&2; exit 1; }
[ "$(id -u)" -eq 0 ] || skip "dpkg -i needs root; this test runs as $(id -un)"
command -v dpkg-shlibdeps > /dev/null || skip "no dpkg-shlibdeps (dpkg-dev)"
if dpkg-query -W -f='${Status}' fractal-mpc 2> /dev/null | grep -q 'installed'; then
  skip "fractal-mpc is installed on this machine; not replacing it"
fi
getent passwd fmpc > /dev/null && skip "a user fmpc exists on this machine"
[ -e /etc/fmpc ] && skip "/etc/fmpc exists on this machine"
[ -e /var/lib/fmpc ] && skip "/var/lib/fmpc exists on this machine"

stage="$(mktemp -d)"
server_pid=""
installed=""
cleanup() {
  if [ -n "$server_pid" ]; then kill -9 "$server_pid" 2> /dev/null || true; fi
  if [ -n "$installed" ]; then
    dpkg --purge fractal-mpc > "$stage/purge.log" 2>&1 || cat "$stage/purge.log" >&2
    rm -rf /var/lib/fmpc /etc/fmpc
    userdel fmpc 2> /dev/null || true
    groupdel fmpc 2> /dev/null || true
  fi
  rm -rf "$stage"
}
trap cleanup EXIT

(cd "$build" && cpack -G DEB -B "$stage/package" > "$stage/cpack.log" 2>&1) ||
  fail "cpack failed: $(tail -5 "$stage/cpack.log")"
deb="$(ls "$stage"/package/fractal-mpc_*.deb 2> /dev/null | head -1)"
[ -n "$deb" ] || fail "cpack made no fractal-mpc_*.deb: $(tail -3 "$stage/cpack.log")"
dpkg-deb --field "$deb" Depends | grep -q 'libgrpc' || fail "Depends lacks the gRPC library"
installed=yes
dpkg -i "$deb" > "$stage/dpkg.log" 2>&1 || fail "dpkg -i failed: $(tail -5 "$stage/dpkg.log")"

for exe in fmpc-server fmpc fmpc-plant; do
  [ -x "/usr/bin/$exe" ] || fail "/usr/bin/$exe not installed"
  "/usr/bin/$exe" --version | grep -q "^$exe [0-9]" || fail "$exe --version did not run"
done
unit=/usr/lib/systemd/system/fmpc-server.service
[ -f "$unit" ] || fail "the unit is not at $unit"
if command -v systemd-analyze > /dev/null; then
  verdict="$(systemd-analyze verify --recursive-errors=no "$unit" 2>&1)" ||
    fail "systemd-analyze verify: $verdict"
  [ -z "$verdict" ] || fail "systemd-analyze verify: $verdict"
fi
getent passwd fmpc > /dev/null || fail "postinst did not create the fmpc user"
[ -f /etc/fmpc/fmpc-server.toml ] || fail "postinst did not write /etc/fmpc/fmpc-server.toml"
[ "$(stat -c %U /var/lib/fmpc)" = fmpc ] || fail "/var/lib/fmpc is not owned by fmpc"

# The unit's command line, as its user. Token files as the README says; a free port.
exec_start="$(sed -n 's/^ExecStart=//p' "$unit")"
user="$(sed -n 's/^User=//p' "$unit")"
[ "${exec_start%% *}" = /usr/bin/fmpc-server ] || fail "ExecStart runs '${exec_start%% *}'"
for t in $(sed -n 's#.*/etc/fmpc/tokens/\([A-Za-z0-9_.-]*\)".*#\1#p' /etc/fmpc/fmpc-server.toml); do
  printf '%s-token-0123456789abcdef\n' "$t" > "/etc/fmpc/tokens/$t"
  chown fmpc:fmpc "/etc/fmpc/tokens/$t"
  chmod 600 "/etc/fmpc/tokens/$t"
done
sed -i 's#^listen = .*#listen = "127.0.0.1:0"#' /etc/fmpc/fmpc-server.toml
# shellcheck disable=SC2086  # the unit's arguments, split as systemd splits them
# setpriv execs the server itself (no parent that would answer SIGTERM in its place).
setpriv --reuid="$user" --regid="$user" --init-groups -- $exec_start > "$stage/server.log" 2>&1 &
server_pid=$!
port="$(wait_until_serving)"  # a failure there ends this script too (set -e)
[ -n "$port" ] || fail "no port in the serving line: $(tail -3 "$stage/server.log")"
grep -q 'auth=tokens' "$stage/server.log" || fail "the configuration's tokens are not in force"
admin_token="$(cat /etc/fmpc/tokens/engineer)"
/usr/bin/fmpc --server "127.0.0.1:$port" --token "$admin_token" health | grep -q SERVING ||
  fail "the installed server does not answer health"
[ "$(stat -c %U /var/lib/fmpc/fmpc.db)" = fmpc ] || fail "the database is not the unit user's"
drain_server
echo "deb_install_test: $(basename "$deb") ($(du -h "$deb" | cut -f1)) installed, served as $user, drained"
