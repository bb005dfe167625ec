#!/usr/bin/env bash
# The tree's style checks. CI runs the format check before the suite (.ci/run); by hand:
#
#   deploy/lint.sh            clang-format (.clang-format) in check mode over every tracked C++
#                             file: exit 1 listing the files it would change (seconds, no build)
#   deploy/lint.sh --fix      rewrite those files in place
#   deploy/lint.sh --thread-safety
#                             also a clang build (build-tsa/) of the targets that use absl's lock
#                             annotations with -Wthread-safety -Werror (about 4 min on 2 cores)
#   deploy/lint.sh --tidy     also clang-tidy (.clang-tidy: bugprone-*, performance-*, the
#                             function-size rule) over the production sources (core, storage,
#                             server, client, plants; not the tests), with the compile database
#                             of build-tidy/, which it configures itself and in which it builds
#                             only the protoc headers (10 min on 2 idle cores, 19 CPU min, measured)
#
# Excepted: deploy/sanitizers/tsan_include/ (a copy of a system header's layout, kept as the
# library has it).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
fix=0 tidy=0 tsa=0
for arg in "$@"; do
  case "$arg" in
    --fix) fix=1 ;;
    --tidy) tidy=1 ;;
    --thread-safety) tsa=1 ;;
    *) echo "usage: deploy/lint.sh [--fix] [--thread-safety] [--tidy]" >&2; exit 2 ;;
  esac
done
format="$(command -v clang-format-14 || command -v clang-format || true)"
[ -n "$format" ] || { echo "lint: no clang-format (deploy/install-deps.sh installs it)" >&2; exit 1; }

mapfile -t files < <(git ls-files '*.cc' '*.h' | grep -v '^deploy/sanitizers/tsan_include/')
if [ "$fix" -eq 1 ]; then
  "$format" -i "${files[@]}"
  echo "lint: formatted ${#files[@]} files"
fi
bad=()
for f in "${files[@]}"; do
  "$format" --dry-run -Werror "$f" > /dev/null 2>&1 || bad+=("$f")
done
if [ ${#bad[@]} -gt 0 ]; then
  echo "lint: ${#bad[@]} of ${#files[@]} files are not clang-formatted (deploy/lint.sh --fix):"
  printf '  %s\n' "${bad[@]}"
  exit 1
fi
echo "lint: clang-format ok (${#files[@]} files)"

if [ "$tsa" -eq 1 ]; then
  # The targets whose classes carry ABSL_GUARDED_BY and friends (fmpc_warnings adds
  # -Wthread-safety under clang; FMPC_WERROR makes a finding an error).
  tsa_build="$root/build-tsa"
  CC=clang CXX=clang++ cmake -S "$root" -B "$tsa_build" -G Ninja -DCMAKE_BUILD_TYPE=Debug \
    -DFMPC_BUILD_TESTS=OFF -DFMPC_BUILD_BENCH=OFF > "$tsa_build.log" 2>&1 ||
    { tail -20 "$tsa_build.log"; echo "lint: cmake for the thread-safety build failed" >&2; exit 1; }
  if ! cmake --build "$tsa_build" -j "${FMPC_JOBS:-$(nproc)}" \
      --target fmpc_storage fmpc_storage_postgres fmpc_server_lib fmpc_nmpc >> "$tsa_build.log" 2>&1; then
    grep -E 'warning:|error:' "$tsa_build.log" | sort -u | head -40
    echo "lint: the clang -Wthread-safety build failed (log: $tsa_build.log)" >&2
    exit 1
  fi
  echo "lint: clang -Wthread-safety ok (fmpc_storage, fmpc_storage_postgres, fmpc_server_lib, fmpc_nmpc)"
fi

if [ "$tidy" -eq 1 ]; then
  tidy_bin="$(command -v clang-tidy-14 || command -v clang-tidy || true)"
  [ -n "$tidy_bin" ] || { echo "lint: no clang-tidy" >&2; exit 1; }
  # Its own configured tree (the project's default build type, as deploy/test.sh builds): the
  # compile database, and the generated protobuf headers the sources include; nothing compiled.
  db="$root/build-tidy"
  cmake -S "$root" -B "$db" -G Ninja -DCMAKE_EXPORT_COMPILE_COMMANDS=ON \
    -DFMPC_BUILD_TESTS=OFF -DFMPC_BUILD_BENCH=OFF > "$db.log" 2>&1 ||
    { tail -20 "$db.log"; echo "lint: cmake for the clang-tidy database failed" >&2; exit 1; }
  cmake --build "$db" --target fmpc_proto_headers >> "$db.log" 2>&1 ||
    { tail -20 "$db.log"; echo "lint: generating the protobuf headers failed" >&2; exit 1; }
  mapfile -t sources < <(git ls-files 'core/*.cc' 'storage/*.cc' 'server/*.cc' 'client/*.cc' \
                           'plants/*.cc' | grep -v '_test\.cc$')
  printf '%s\n' "${sources[@]}" |
    xargs -P "${FMPC_JOBS:-$(nproc)}" -n 4 "$tidy_bin" -p "$db" --quiet > "$db/clang-tidy.log" 2>&1 || true
  if grep -q ': warning: \|: error: ' "$db/clang-tidy.log"; then
    grep ': warning: \|: error: ' "$db/clang-tidy.log" | sort -u
    echo "lint: clang-tidy findings above (full log: $db/clang-tidy.log)"
    exit 1
  fi
  echo "lint: clang-tidy ok (${#sources[@]} files)"
fi
