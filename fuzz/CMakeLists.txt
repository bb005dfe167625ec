# fuzz/: libFuzzer targets (built only with clang and -DFMPC_FUZZ=ON; deploy/fuzz.sh runs them).
# Every project target of such a build is compiled with -fsanitize=fuzzer-no-link (coverage) and,
# through FMPC_SANITIZE=address, ASan + UBSan; the targets themselves link libFuzzer's main.

# fmpc_fuzzer(name SOURCES ... DEPS ...): one libFuzzer executable.
function(fmpc_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  fmpc_warnings(${name})
endfunction()

fmpc_fuzzer(fuzz_raw_rule_set_blob SOURCES raw_rule_set_blob_fuzzer.cc DEPS fmpc_rules)
fmpc_fuzzer(fuzz_fractal_rule_set_blob SOURCES fractal_rule_set_blob_fuzzer.cc DEPS fmpc_fractal)
fmpc_fuzzer(fuzz_predict_request
  SOURCES predict_request_fuzzer.cc fuzz_model_specs.cc DEPS fmpc_server_lib)
fmpc_fuzzer(fuzz_optimize_move_request
  SOURCES optimize_move_request_fuzzer.cc fuzz_model_specs.cc DEPS fmpc_server_lib)
fmpc_fuzzer(fuzz_ingest_batch SOURCES ingest_batch_fuzzer.cc DEPS fmpc_server_lib)
fmpc_fuzzer(fuzz_csv_samples SOURCES csv_samples_fuzzer.cc DEPS fmpc_client)

# Writes the seed corpora (fuzz/corpus/NAME/); run by hand when a format changes.
add_executable(fmpc_fuzz_seeds make_seeds.cc fuzz_model_specs.cc)
target_link_libraries(fmpc_fuzz_seeds PRIVATE fmpc_server_lib fmpc_rules fmpc_fractal)
fmpc_warnings(fmpc_fuzz_seeds)
