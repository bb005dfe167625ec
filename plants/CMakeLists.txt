# plants/: SUNDIALS CVODES simulators of the paper's three plants, excitation, scenarios, the
# closed-loop runner and the fmpc-plant executable.
fmpc_library(fmpc_plants
  SOURCES
    closed_loop.cc
    column.cc
    cstr.cc
    heater.cc
    identification.cc
    internal/methanol_water.cc
    internal/tagged_plant.cc
    jacketed_cstr.cc
    nmpc_controller.cc
    physical_model_predictor.cc
    pid_controller.cc
    plant.cc
    plant_registry.cc
    prbs.cc
    scenario.cc
    steady_state.cc
    sundials_handles.cc
    wiener_hammerstein.cc
  DEPS fmpc_base fmpc_pid fmpc_nmpc fmpc_timeseries fmpc_rules
  SYSTEM_DEPS SUNDIALS::cvodes_shared SUNDIALS::nvecserial_shared
              SUNDIALS::sunlinsoldense_shared SUNDIALS::sunlinsolband_shared
              SUNDIALS::sunmatrixdense_shared SUNDIALS::sunmatrixband_shared)

# The plants as a DCS in front of fmpc-server (links the client library).
add_subdirectory(dcs)

# The executable: the only code in plants/ that writes files (result_writer.cc).
fmpc_executable(fmpc-plant
  SOURCES fmpc_plant_main.cc result_writer.cc
  DEPS fmpc_version fmpc_plants fmpc_plants_dcs CLI11::CLI11 nlohmann_json::nlohmann_json)

# `fmpc-plant experiment` comes from experiments/, which links itself into fmpc-plant.
