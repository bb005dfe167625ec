fmpc_test(fmpc_server_unit_test
  SOURCES auth_test.cc config_test.cc listen_policy_test.cc
  DEPS fmpc_server_lib)

# Real server on loopback, real SQLite file in a temp dir: no mocks of gRPC or SQLite.
fmpc_test(fmpc_server_api_test
  SOURCES api_test.cc historian_test.cc
  DEPS fmpc_server_lib fmpc_client)

# fmpc-server as a child process (SIGTERM drain, exit codes).
fmpc_test(fmpc_server_lifecycle_test
  SOURCES lifecycle_test.cc
  DEPS fmpc_server_lib fmpc_client fmpc_storage)
if(TARGET fmpc_server_lifecycle_test)
  add_dependencies(fmpc_server_lifecycle_test fmpc-server)
endif()
