# Storage and API tests: real SQLite files in a temporary directory, no mocks.
fmpc_test(fmpc_proto_test SOURCES proto_compile_test.cc DEPS fmpc_proto)
fmpc_test(fmpc_storage_test
  SOURCES sample_store_test.cc rule_set_repository_test.cc store_open_test.cc
          store_contract_test.cc writer_test.cc move_audit_test.cc rebuild_locks_test.cc
  DEPS fmpc_storage fmpc_storage_testing fmpc_testing_stores)
# Forks children and kills them with SIGKILL; its own executable so that no other test's threads
# exist at fork time.
fmpc_test(fmpc_storage_durability_test
  SOURCES durability_test.cc
  DEPS fmpc_storage)


# PostgreSQL only: restarts of the test cluster under a running store, replicas on one database,
# rebuild locks, retention, migrations (skipped, saying so, without a test cluster).
fmpc_test(fmpc_storage_postgres_test
  SOURCES pg_store_test.cc
  DEPS fmpc_storage fmpc_storage_postgres fmpc_testing_stores PkgConfig::LIBPQ)
