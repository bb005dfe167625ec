#!/usr/bin/env bash
# Proves the arrows of docs/DESIGN.md §2 point one way: core/ does no I/O and knows nothing of gRPC,
# protobuf or SQLite; storage/ knows nothing of gRPC or protobuf; nothing below server/ includes it.
set -u
root="${1:?usage: layering_test.sh SOURCE_DIR}"
cd "$root" || exit 2
fail=0
check() {  # check FOLDER REGEX WHY
  local hits
  hits=$(grep -rnE --include='*.h' --include='*.cc' "$2" "$1" 2>/dev/null)
  if [ -n "$hits" ]; then
    echo "layering: $1 must not include $3:"
    echo "$hits"
    fail=1
  fi
}
check core '#include[[:space:]]*[<"](sqlite3\.h|grpcpp/|grpc/|google/protobuf/|fstream|iostream|cstdio|stdio\.h|spdlog/)' \
  'I/O, SQLite, gRPC, protobuf or logging headers'
check core '#include[[:space:]]*"(storage|server|client|plants|proto)/' 'anything outside core/'
check core '\.pb\.h"' 'generated protobuf headers'
check storage '#include[[:space:]]*[<"](grpcpp/|grpc/|google/protobuf/)' 'gRPC or protobuf'
check storage '#include[[:space:]]*"(server|client|plants)/' 'server, client or plants'
check plants '#include[[:space:]]*"(server|storage)/' 'server or storage (plants talk to the server via client/)'
check client '#include[[:space:]]*"(server|storage|plants)/' 'server, storage or plants'
# experiments/ is the application on top: nothing below uses it but fmpc-plant's main, which
# hands it the `experiment` subcommand.
for folder in core storage server client; do
  check "$folder" '#include[[:space:]]*"experiments/' 'experiments/ (the application on top)'
done
# testing/ serves the tests and the benchmarks only.
for folder in core storage server client plants experiments; do
  check "$folder" '#include[[:space:]]*"testing/' 'testing/ (helpers of the tests and benchmarks)'
done
hits=$(grep -rnE --include='*.h' --include='*.cc' '#include[[:space:]]*"experiments/' plants |
       grep -v '^plants/fmpc_plant_main\.cc:')
if [ -n "$hits" ]; then
  echo "layering: plants/ must not include experiments/ (only fmpc_plant_main.cc may):"
  echo "$hits"
  fail=1
fi
if [ "$fail" -eq 0 ]; then echo "layering: ok"; fi
exit "$fail"
