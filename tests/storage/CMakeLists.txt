# Storage and API tests: real SQLite files in a temporary directory, no mocks.
fmpc_test(fmpc_proto_test SOURCES proto_compile_test.cc DEPS fmpc_proto)
