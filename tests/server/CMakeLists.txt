fmpc_test(fmpc_server_unit_test
  SOURCES auth_test.cc config_test.cc listen_policy_test.cc
  DEPS fmpc_server_lib)
