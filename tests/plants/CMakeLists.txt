fmpc_test(fmpc_plants_test
  SOURCES closed_loop_test.cc plant_models_test.cc
  DEPS fmpc_plants)
