# Tests of core/fractal. The shared test helpers (tests/core/testing) are not in the
# tests/core loop yet, so they are added from here, once.
if(NOT TARGET fmpc_core_testing)
  add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../testing ${CMAKE_CURRENT_BINARY_DIR}/testing)
endif()
fmpc_test(fmpc_fractal_test
  SOURCES cstr_test_plant_test.cc incremental_rules_test.cc fractal_reducer_test.cc
          fractal_dimension_test.cc fractal_predictor_test.cc direction_tree_test.cc
  DEPS fmpc_fractal fmpc_core_testing)
