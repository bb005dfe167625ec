fmpc_benchmark(fmpc_plants_bench
  SOURCES plant_bench.cc
  DEPS fmpc_plants)
