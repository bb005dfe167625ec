#!/usr/bin/env bash
# A private PostgreSQL cluster for the tests: initdb + pg_ctl in a folder of its own, listening
# on 127.0.0.1 only, trust authentication, owned by an unprivileged user (PostgreSQL refuses to
# run as root; as root the cluster runs as the `postgres` account Debian's package creates).
#
#   deploy/pg_cluster.sh start DIR [PORT]  creates DIR (if new) and starts it; prints its URL
#   deploy/pg_cluster.sh restart DIR       immediate restart (as after a crash: WAL recovery)
#   deploy/pg_cluster.sh stop DIR          stops it (the folder stays; remove it yourself)
#
# FMPC_PG_FSYNC=on starts it with PostgreSQL's durable default instead (benchmarks).
# Exit status 3 from start: PostgreSQL is not installed (deploy/install-deps.sh installs it).
set -euo pipefail

bindir="${FMPC_PG_BINDIR:-}"
if [ -z "$bindir" ]; then
  for d in /usr/lib/postgresql/*/bin; do [ -x "$d/initdb" ] && bindir="$d"; done
fi

usage() {
  echo "usage: deploy/pg_cluster.sh start DIR [PORT] | restart DIR | stop DIR" >&2
  exit 2
}

# as_owner CMD...: runs CMD as the cluster's owner.
as_owner() {
  if [ "$(id -u)" -eq 0 ]; then
    runuser -u postgres -- "$@"
  else
    "$@"
  fi
}

[ $# -ge 2 ] || usage
action="$1"
dir="$2"
if [ -z "$bindir" ]; then
  echo "deploy/pg_cluster.sh: PostgreSQL is not installed (no /usr/lib/postgresql/*/bin/initdb)" >&2
  exit 3
fi

case "$action" in
  start)
    port="${3:-$((20000 + RANDOM % 20000))}"
    if [ ! -f "$dir/data/PG_VERSION" ]; then
      mkdir -p "$dir/data"
      [ "$(id -u)" -eq 0 ] && chown -R postgres: "$dir"
      as_owner "$bindir/initdb" -D "$dir/data" --auth=trust --username=postgres \
        --encoding=UTF8 --no-instructions >"$dir/initdb.log"
    fi
    # Small and quick. fsync=off: a restart in immediate mode kills the server's processes, not
    # the machine, so what they wrote survives in the OS either way; without it the end-of-recovery
    # checkpoint syncs every test database's files (seconds, or a minute on a busy disk). Power-loss
    # durability is PostgreSQL's own (fsync and synchronous_commit on, its defaults), not the
    # tests' subject. Commits still wait for their WAL write (synchronous_commit stays on).
    as_owner "$bindir/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 60 \
      -o "-c listen_addresses=127.0.0.1 -c port=$port -c unix_socket_directories=$dir/data \
          -c max_connections=300 -c shared_buffers=64MB -c fsync=${FMPC_PG_FSYNC:-off}" start >/dev/null
    echo "$port" >"$dir/port"
    echo "postgresql://postgres@127.0.0.1:$port/postgres"
    ;;
  restart)
    as_owner "$bindir/pg_ctl" -D "$dir/data" -l "$dir/server.log" -w -t 60 -m immediate \
      restart >/dev/null
    ;;
  stop)
    as_owner "$bindir/pg_ctl" -D "$dir/data" -w -t 60 -m fast stop >/dev/null
    ;;
  *) usage ;;
esac
