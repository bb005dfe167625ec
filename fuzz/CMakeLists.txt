# fuzz/: the fuzz targets. With -DFMPC_FUZZ=ON (clang only; deploy/fuzz.sh) each is a libFuzzer
# executable: every project target of such a build is compiled with -fsanitize=fuzzer-no-link
# (coverage) and, through FMPC_SANITIZE=address, ASan + UBSan; the targets link libFuzzer's main.
# In a normal build with tests they are linked together into fmpc_fuzz_smoke (smoke_main.cc),
# which ctest runs for FMPC_FUZZ_SMOKE_SECONDS per target on the checked-in corpus (Fuzz.NAME).

# fmpc_fuzzer(name SOURCES ... DEPS ...): one libFuzzer executable.
function(fmpc_fuzzer name)
  fmpc_executable(${name} ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

# Every target is NAME_fuzzer.cc with its seeds in corpus/NAME/.
set(FMPC_FUZZ_TARGETS
  raw_rule_set_blob fractal_rule_set_blob predict_request optimize_move_request ingest_batch
  csv_samples grpc_request)

if(FMPC_FUZZ)
  fmpc_fuzzer(fuzz_raw_rule_set_blob SOURCES raw_rule_set_blob_fuzzer.cc DEPS fmpc_rules)
  fmpc_fuzzer(fuzz_fractal_rule_set_blob SOURCES fractal_rule_set_blob_fuzzer.cc DEPS fmpc_fractal)
  fmpc_fuzzer(fuzz_predict_request
    SOURCES predict_request_fuzzer.cc fuzz_model_specs.cc DEPS fmpc_server_lib)
  fmpc_fuzzer(fuzz_optimize_move_request
    SOURCES optimize_move_request_fuzzer.cc fuzz_model_specs.cc DEPS fmpc_server_lib)
  fmpc_fuzzer(fuzz_ingest_batch SOURCES ingest_batch_fuzzer.cc DEPS fmpc_server_lib)
  fmpc_fuzzer(fuzz_csv_samples SOURCES csv_samples_fuzzer.cc DEPS fmpc_client)
  fmpc_fuzzer(fuzz_grpc_request
    SOURCES grpc_request_fuzzer.cc fuzz_model_specs.cc DEPS fmpc_server_lib fmpc_client)
else()
  # One executable for all targets: each target's entry point is renamed FmpcFuzz<Name>.
  set(sources smoke_main.cc fuzz_model_specs.cc)
  foreach(target IN LISTS FMPC_FUZZ_TARGETS)
    string(REPLACE "_" ";" words ${target})
    set(entry FmpcFuzz)
    foreach(word IN LISTS words)
      string(SUBSTRING ${word} 0 1 first)
      string(TOUPPER ${first} first)
      string(SUBSTRING ${word} 1 -1 rest)
      string(APPEND entry ${first}${rest})
    endforeach()
    set_source_files_properties(${target}_fuzzer.cc
      PROPERTIES COMPILE_DEFINITIONS LLVMFuzzerTestOneInput=${entry})
    list(APPEND sources ${target}_fuzzer.cc)
  endforeach()
  fmpc_executable(fmpc_fuzz_smoke
    SOURCES ${sources}
    DEPS fmpc_server_lib fmpc_client fmpc_rules fmpc_fractal)
  set(FMPC_FUZZ_SMOKE_SECONDS 10 CACHE STRING "Seconds of mutations per fuzz target in ctest")
  foreach(target IN LISTS FMPC_FUZZ_TARGETS)
    add_test(NAME Fuzz.${target}
      COMMAND fmpc_fuzz_smoke ${target} ${FMPC_FUZZ_SMOKE_SECONDS}
              ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target}
      WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
    set_tests_properties(Fuzz.${target} PROPERTIES TIMEOUT 300 LABELS fuzz)
  endforeach()
endif()

# Writes the seed corpora (fuzz/corpus/NAME/); run by hand when a format changes.
fmpc_executable(fmpc_fuzz_seeds
  SOURCES make_seeds.cc fuzz_model_specs.cc
  DEPS fmpc_server_lib fmpc_rules fmpc_fractal)
