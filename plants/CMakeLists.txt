# plants/: SUNDIALS CVODES simulators of the paper's three plants, excitation, scenarios, the
# closed-loop runner and the fmpc-plant executable.
fmpc_library(fmpc_plants
  SOURCES
    column.cc
    cstr.cc
    internal/methanol_water.cc
    jacketed_cstr.cc
    plant.cc
    steady_state.cc
    sundials_handles.cc
  DEPS fmpc_base
  SYSTEM_DEPS SUNDIALS::cvodes_shared SUNDIALS::nvecserial_shared
              SUNDIALS::sunlinsoldense_shared SUNDIALS::sunlinsolband_shared
              SUNDIALS::sunmatrixdense_shared SUNDIALS::sunmatrixband_shared)
