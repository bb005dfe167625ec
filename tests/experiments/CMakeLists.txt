# Experiments.SmokeAll: `fmpc-plant experiment all --quick` against a private fmpc-server.
if(TARGET fmpc-plant AND TARGET fmpc-server AND TARGET fmpc_experiments)
  fmpc_test(fmpc_experiments_test
    SOURCES experiments_smoke_test.cc
    DEPS absl::strings nlohmann_json::nlohmann_json
    TIMEOUT 400
    LABELS integration)
  if(TARGET fmpc_experiments_test)
    target_compile_definitions(fmpc_experiments_test PRIVATE
      FMPC_PLANT_BINARY="$<TARGET_FILE:fmpc-plant>"
      FMPC_SERVER_BINARY_PATH="$<TARGET_FILE:fmpc-server>")
    # fmpc-server is found by fmpc-plant ($FMPC_SERVER_BINARY or the build tree's).
    add_dependencies(fmpc_experiments_test fmpc-plant)
  endif()
endif()

# Fig. 13's physical-model baseline on the column: the sensitivity routes agree (unit level).
fmpc_test(fmpc_physical_baseline_test
  SOURCES physical_baseline_test.cc
  DEPS fmpc_plants
  TIMEOUT 300)
