# Core math benchmarks: one fmpc_benchmark block per program.
fmpc_benchmark(fmpc_rules_bench
  SOURCES rules_bench.cc
  DEPS fmpc_rules)
# core/fractal: τ and χ timings (fmpc_fractal_bench) and the docs/DESIGN.md §10 accuracy table
# (fmpc_fractal_accuracy, a measurement program; docs/MODEL.md).
fmpc_benchmark(fmpc_fractal_bench
  SOURCES fractal_bench.cc
  DEPS fmpc_fractal fmpc_testing)
if(FMPC_BUILD_BENCH)
  fmpc_executable(fmpc_fractal_accuracy
    SOURCES fractal_accuracy.cc
    DEPS fmpc_fractal fmpc_rules fmpc_testing)
endif()
# core/nmpc: OptimizeMove in process, closed loop on the LTI predictor (docs/NMPC.md).
fmpc_benchmark(fmpc_nmpc_bench
  SOURCES nmpc_bench.cc
  DEPS fmpc_nmpc fmpc_rules)
