# End-to-end: a real fmpc-server (in process, loopback, SQLite in a temp dir), the plants as the
# DCS (plants/dcs), the `fmpc` and `fmpc-plant` executables as child processes.
if(TARGET fmpc_server_lib AND TARGET fmpc_plants_dcs)
  fmpc_test(fmpc_e2e_test
    SOURCES identify_rebuild_control_test.cc dcs_cli_test.cc heater_defaults_test.cc cli_test.cc
            loop_test.cc web_test.cc
    DEPS fmpc_server_lib fmpc_plants_dcs fmpc_client
    TIMEOUT 240
    LABELS integration)
  if(TARGET fmpc_e2e_test)
    target_compile_definitions(fmpc_e2e_test PRIVATE
      FMPC_CLI_BINARY="$<TARGET_FILE:fmpc>"
      FMPC_PLANT_BINARY="$<TARGET_FILE:fmpc-plant>")
    add_dependencies(fmpc_e2e_test fmpc fmpc-plant)
  endif()
endif()
