fmpc_test(fmpc_plants_test
  SOURCES closed_loop_test.cc plant_models_test.cc
  DEPS fmpc_plants)
fmpc_test(fmpc_plants_model_test
  SOURCES free_run_test.cc
  DEPS fmpc_plants fmpc_model)
fmpc_test(fmpc_plants_nmpc_test
  SOURCES physical_model_predictor_test.cc closed_loop_nmpc_test.cc
  DEPS fmpc_plants fmpc_rules fmpc_fractal)

# The fmpc-plant CLI: the steady-state JSON shape and clear failures on bad names.
if(FMPC_BUILD_TESTS AND TARGET fmpc-plant)
  add_test(NAME FmpcPlant.ColumnSteadyStateJson
           COMMAND fmpc-plant steady-state --plant column --json)
  set_tests_properties(FmpcPlant.ColumnSteadyStateJson PROPERTIES
    PASS_REGULAR_EXPRESSION "^\\{\"x_D\":0\\.9987[0-9]*,\"x_B\":0\\.000[0-9]*,\"trays\":\\[\\{\"tray\":1,\"x\":[0-9.e-]+,\"y\":[0-9.e-]+,\"T_C\":99\\.[0-9]+,\"L\":[0-9.]+,\"V\":[0-9.]+\\}")
  add_test(NAME FmpcPlant.UnknownPlantIsAnError
           COMMAND fmpc-plant steady-state --plant boiler)
  set_tests_properties(FmpcPlant.UnknownPlantIsAnError PROPERTIES WILL_FAIL TRUE)
  add_test(NAME FmpcPlant.UnknownScenarioIsAnError
           COMMAND fmpc-plant simulate --plant cstr --scenario fig99 --out ${CMAKE_CURRENT_BINARY_DIR}/cli_out)
  set_tests_properties(FmpcPlant.UnknownScenarioIsAnError PROPERTIES WILL_FAIL TRUE)
  add_test(NAME FmpcPlant.SimulateFig7PrintsMetricsAndTuning
           COMMAND fmpc-plant simulate --plant cstr --scenario fig7 --controller pid --out ${CMAKE_CURRENT_BINARY_DIR}/cli_out)
  set_tests_properties(FmpcPlant.SimulateFig7PrintsMetricsAndTuning PROPERTIES
    PASS_REGULAR_EXPRESSION "\"tuning\":\"R<-T_i: Kc=[0-9.e+]+, tauI=[0-9.e+]+, tauD=[0-9.e+]+, N=10\".*\"iae\":0\\.[0-9]+")
endif()
