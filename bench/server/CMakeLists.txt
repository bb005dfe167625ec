# bench/server: fmpc-bench, the closed-loop gRPC load generator (docs/BENCHMARKS.md), and its tests.
# It does not use Google Benchmark: built with the benchmarks (FMPC_BUILD_BENCH) or with the tests,
# so that the sanitizer suites (which turn the benchmarks off) still run LoadMix.* and its
# integration tests.
if(NOT FMPC_BUILD_BENCH AND NOT FMPC_BUILD_TESTS)
  return()
endif()

fmpc_library(fmpc_bench_load
  SOURCES bench_fixture.cc latency_histogram.cc load_generator.cc load_report.cc plant_loops.cc
  DEPS fmpc_client fmpc_proto absl::status absl::statusor absl::strings absl::str_format
       absl::time
  SYSTEM_DEPS gRPC::grpc++ nlohmann_json::nlohmann_json)

fmpc_executable(fmpc-bench SOURCES fmpc_bench_main.cc DEPS fmpc_version fmpc_bench_load CLI11::CLI11)
# GCC 12 reports a false -Wnull-dereference inside libstdc++ as inlined from CLI11's
# StringTools.hpp (as for client/'s fmpc); it is not in our code.
target_compile_options(fmpc-bench PRIVATE -Wno-null-dereference)

fmpc_test(fmpc_bench_load_test
  SOURCES latency_histogram_test.cc load_report_test.cc
  DEPS fmpc_bench_load)

# Starts the real fmpc-server on a loopback port with a temporary SQLite file and runs fmpc-bench.
if(TARGET fmpc-server)
  fmpc_test(fmpc_bench_integration_test
    SOURCES fmpc_bench_integration_test.cc
    DEPS fmpc_proto protobuf::libprotobuf absl::strings
    TIMEOUT 120
    LABELS integration)
  if(TARGET fmpc_bench_integration_test)
    target_compile_definitions(fmpc_bench_integration_test PRIVATE
      FMPC_SERVER_BINARY="$<TARGET_FILE:fmpc-server>"
      FMPC_BENCH_BINARY="$<TARGET_FILE:fmpc-bench>")
    add_dependencies(fmpc_bench_integration_test fmpc-server fmpc-bench)
  endif()
endif()

# Short mixed-load, overload and deadline run (deploy/load.sh is the 60 s, 64-client version).
if(TARGET fmpc-server)
  fmpc_test(fmpc_bench_load_mix_test
    SOURCES load_mix_test.cc
    DEPS fmpc_client fmpc_server_lib fmpc_proto protobuf::libprotobuf
    TIMEOUT 120
    LABELS integration)
  if(TARGET fmpc_bench_load_mix_test)
    target_compile_definitions(fmpc_bench_load_mix_test PRIVATE
      FMPC_BENCH_BINARY="$<TARGET_FILE:fmpc-bench>")
    add_dependencies(fmpc_bench_load_mix_test fmpc-server fmpc-bench)
  endif()
endif()

if(FMPC_BUILD_TESTS AND TARGET fmpc-bench)
  add_test(NAME Cli.VersionOf_fmpc-bench COMMAND fmpc-bench --version)
  set_tests_properties(Cli.VersionOf_fmpc-bench PROPERTIES
    PASS_REGULAR_EXPRESSION "^fmpc-bench ${PROJECT_VERSION} \\(git ([0-9a-f]+|unknown)\\)")
endif()
