# Storage and API tests: real SQLite files in a temporary directory, no mocks.
fmpc_test(fmpc_proto_test SOURCES proto_compile_test.cc DEPS fmpc_proto)
fmpc_test(fmpc_storage_test
  SOURCES sample_store_test.cc rule_set_repository_test.cc store_open_test.cc
  DEPS fmpc_storage)
