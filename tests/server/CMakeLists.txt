fmpc_test(fmpc_server_unit_test
  SOURCES auth_test.cc config_test.cc listen_policy_test.cc
  DEPS fmpc_server_lib)

# Real server on loopback, real SQLite file in a temp dir.
fmpc_test(fmpc_server_api_test
  SOURCES historian_test.cc
  DEPS fmpc_server_lib fmpc_client)
