fmpc_test(fmpc_plants_test
  SOURCES plant_models_test.cc
  DEPS fmpc_plants)
