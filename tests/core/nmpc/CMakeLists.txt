fmpc_test(fmpc_nmpc_test
  SOURCES nmpc_test.cc closed_loop_test.cc problem_test.cc linear_predictor_test.cc
          solver_thread_test.cc dense_qp_test.cc
  DEPS fmpc_nmpc absl::synchronization)

# The NMPC on the rule predictors of core/rules and core/fractal (built by other folders; the
# test is added once they exist). The shared CSTR helper comes from testing/.
if(TARGET fmpc_rules AND TARGET fmpc_fractal AND FMPC_BUILD_TESTS)
  fmpc_test(fmpc_nmpc_rules_test
    SOURCES rule_predictors_test.cc
    DEPS fmpc_nmpc fmpc_rules fmpc_fractal fmpc_testing)
endif()
