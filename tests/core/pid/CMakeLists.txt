fmpc_test(fmpc_pid_test
  SOURCES pid_test.cc fopdt_test.cc tuner_test.cc
  DEPS fmpc_pid)
