# Tests of core/fractal (the CSTR test plant comes from testing/).
fmpc_test(fmpc_fractal_test
  SOURCES cstr_test_plant_test.cc incremental_rules_test.cc fractal_reducer_test.cc
          fractal_dimension_test.cc fractal_predictor_test.cc direction_tree_test.cc
  DEPS fmpc_fractal fmpc_testing)
