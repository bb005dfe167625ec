#!/usr/bin/env bash
# Install.StagedInstallServes: `cmake --install` of this build into a staging root (DESTDIR): every
# piece in place, the installed binaries run, the unit passes `systemd-analyze verify` (where
# systemd is installed), and the installed server starts from the installed
# unit's ExecStart with the installed example configuration (db and token files pointed into the
# staging root) and drains on SIGTERM with exit 0.
#
#   tests/install_test.sh BUILD_DIR BINDIR LIBDIR DOCDIR DATADIR     (the install's full paths)
set -euo pipefail
build="$1" bindir="$2" libdir="$3" docdir="$4" datadir="$5"
stage="$(mktemp -d)"
server_pid=""
cleanup() {
  if [ -n "$server_pid" ]; then kill -9 "$server_pid" 2>/dev/null || true; fi
  rm -rf "$stage"
}
trap cleanup EXIT
# shellcheck source=tests/installed_server.sh
source "$(dirname "${BASH_SOURCE[0]}")/installed_server.sh"
fail() { echo "install_test: $*" >&2; exit 1; }

DESTDIR="$stage/root" cmake --install "$build" > "$stage/install.log" || fail "cmake --install failed: $(tail -5 "$stage/install.log")"
root="$stage/root"
for exe in fmpc-server fmpc fmpc-plant; do
  [ -x "$root$bindir/$exe" ] || fail "$bindir/$exe not installed"
  "$root$bindir/$exe" --version | grep -q '^'"$exe"' [0-9]' || fail "$exe --version did not run"
done
unit="$root$libdir/systemd/system/fmpc-server.service"
[ -f "$unit" ] || fail "the systemd unit is not installed"
for f in "$docdir/examples/fmpc-server.example.toml" "$docdir/GUIDE.md" "$docdir/API.md" \
         "$datadir/fmpc/models/cstr.toml"; do
  [ -f "$root$f" ] || fail "$f not installed"
done

# The unit as systemd reads it, against the staged root (its ExecStart must exist there).
if command -v systemd-analyze > /dev/null; then
  verdict="$(systemd-analyze verify --recursive-errors=no --root="$root" "$unit" 2>&1)" ||
    fail "systemd-analyze verify: $verdict"
  [ -z "$verdict" ] || fail "systemd-analyze verify: $verdict"
else
  echo "install_test: no systemd-analyze on this machine: the unit is not verified"
fi

# The unit's command line, with the example configuration made to point into the stage.
exec_start="$(sed -n 's/^ExecStart=//p' "$unit")"
binary="${exec_start%% *}"
[ "$binary" = "$bindir/fmpc-server" ] || fail "ExecStart runs '$binary', not the installed $bindir/fmpc-server"
mkdir -p "$stage/tokens"
for t in dcs-gateway control-room engineer; do
  printf '%s-token-0123456789abcdef\n' "$t" > "$stage/tokens/$t"
  chmod 600 "$stage/tokens/$t"
done
sed -e "s#/var/lib/fmpc/fmpc.db#$stage/fmpc.db#" -e "s#/etc/fmpc/tokens/#$stage/tokens/#" \
    -e 's#^listen = .*#listen = "127.0.0.1:0"#' \
    "$root$docdir/examples/fmpc-server.example.toml" > "$stage/fmpc-server.toml"
args="${exec_start#* }"
args="${args//\/etc\/fmpc\/fmpc-server.toml/$stage/fmpc-server.toml}"
# shellcheck disable=SC2086  # the unit's arguments, split as systemd splits them
"$root$binary" $args > "$stage/server.log" 2>&1 &
server_pid=$!
wait_until_serving > /dev/null
grep -q 'auth=tokens' "$stage/server.log" || fail "the example configuration's tokens are not in force"
drain_server
echo "install_test: staged install ok ($(du -sh "$root" | cut -f1)), the installed server served and drained"
