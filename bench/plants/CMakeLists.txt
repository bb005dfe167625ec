fmpc_benchmark(fmpc_plants_bench
  SOURCES plant_bench.cc
  DEPS fmpc_plants)
# OptimizeMove in process on recorded closed-loop windows (Fig. 7 CSTR with S and R1, the
# column with S, scaling in N0, |S| and ny×nu): docs/PERFORMANCE.md.
fmpc_benchmark(fmpc_optimize_move_bench
  SOURCES optimize_move_bench.cc nmpc_workloads.cc
  DEPS fmpc_plants fmpc_rules fmpc_fractal)
# The t-norm table of docs/NMPC.md (a measurement program, not a benchmark).
if(FMPC_BUILD_BENCH)
  fmpc_executable(fmpc_tnorm_table
    SOURCES tnorm_table.cc nmpc_workloads.cc
    DEPS fmpc_plants fmpc_rules fmpc_fractal)
endif()
# The model validation table of docs/MODEL.md (a measurement program, not a benchmark).
if(FMPC_BUILD_BENCH)
  fmpc_executable(fmpc_model_validation
    SOURCES model_validation.cc
    DEPS fmpc_plants fmpc_model)
endif()
