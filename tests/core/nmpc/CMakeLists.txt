fmpc_test(fmpc_nmpc_test
  SOURCES nmpc_test.cc closed_loop_test.cc problem_test.cc linear_predictor_test.cc
          solver_thread_test.cc
  DEPS fmpc_nmpc absl::synchronization)
