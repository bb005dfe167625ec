# experiments/: `fmpc-plant experiment` — the paper's figures and Table 3 through
# fmpc-server (identification streamed, RebuildRuleSet, Control.OptimizeMove), CSV/PNG/JSON.
fmpc_library(fmpc_experiments
  SOURCES experiment_command.cc experiment_support.cc experiments.cc physical_baseline.cc
          private_server.cc
  DEPS fmpc_plants_dcs fmpc_plants fmpc_client fmpc_fractal fmpc_proto absl::status
       absl::statusor absl::strings absl::str_format
  SYSTEM_DEPS CLI11::CLI11 nlohmann_json::nlohmann_json)
if(TARGET fmpc-server)
  target_compile_definitions(fmpc_experiments PRIVATE
    FMPC_DEFAULT_SERVER_BINARY="$<TARGET_FILE:fmpc-server>")
endif()
if(TARGET fmpc-plant)
  target_link_libraries(fmpc-plant PRIVATE fmpc_experiments)
endif()
