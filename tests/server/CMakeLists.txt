fmpc_test(fmpc_server_unit_test
  SOURCES auth_test.cc config_test.cc listen_policy_test.cc
  DEPS fmpc_server_lib)

# The rebuild lock and the model cache over the in-memory store (memory_context.h): the real
# build and cache, the store changed behind their back.
fmpc_test(fmpc_server_store_test
  SOURCES model_cache_test.cc rebuild_lock_test.cc
  DEPS fmpc_server_lib fmpc_client fmpc_storage_testing)

# Real server on loopback, real SQLite file in a temp dir: no mocks of gRPC or SQLite.
fmpc_test(fmpc_server_api_test
  SOURCES api_test.cc audit_test.cc historian_test.cc metrics_test.cc validation_test.cc
          safety_test.cc
  DEPS fmpc_server_lib fmpc_client)

# Orders chosen from the history of a simulated plant (plants/ makes the data).
fmpc_test(fmpc_server_orders_test
  SOURCES orders_test.cc
  DEPS fmpc_server_lib fmpc_client fmpc_plants)

# fmpc-server as a child process (SIGTERM drain, exit codes).
fmpc_test(fmpc_server_lifecycle_test
  SOURCES lifecycle_test.cc
  DEPS fmpc_server_lib fmpc_client fmpc_storage)
if(TARGET fmpc_server_lifecycle_test)
  add_dependencies(fmpc_server_lifecycle_test fmpc-server)
endif()

# kill -9 at random points of ingest, rebuild, activation and checkpoint; disk full
# (FMPC_FAULT_TRIALS trials each, default 5; deploy/faults.sh runs 20).
fmpc_test(fmpc_server_fault_test
  SOURCES fault_test.cc
  DEPS fmpc_server_lib fmpc_client fmpc_storage
  TIMEOUT 300)
if(TARGET fmpc_server_fault_test)
  # fmpc-server's own main and libraries over the storage-fault shim (fault_vfs.h): its SQLite
  # calls go through a VFS that fails writes and syncs on command, or loses unsynced writes when
  # the process is killed. Built for the tests only; never installed.
  fmpc_executable(fmpc-server-fault-vfs
    SOURCES ${PROJECT_SOURCE_DIR}/server/main.cc fault_vfs.cc
    DEPS fmpc_version fmpc_server_lib CLI11::CLI11 SQLite::SQLite3)
  add_dependencies(fmpc_server_fault_test fmpc-server fmpc-server-fault-vfs)
endif()

# TLS with certificates made by openssl at test time; tokens never logged; oversized messages;
# SQL only through bound parameters.
fmpc_test(fmpc_server_security_test
  SOURCES security_test.cc tls_test.cc
  DEPS fmpc_server_lib fmpc_client fmpc_storage)
if(TARGET fmpc_server_security_test)
  add_dependencies(fmpc_server_security_test fmpc-server)
endif()

# Two fmpc-server replicas on one PostgreSQL database (testing/postgres.h; every test skips
# without the test cluster), killed with SIGKILL mid-rebuild and under a control loop.
fmpc_test(fmpc_server_replicas_test
  SOURCES replicas_test.cc
  DEPS fmpc_server_lib fmpc_client fmpc_testing_postgres)
if(TARGET fmpc_server_replicas_test)
  add_dependencies(fmpc_server_replicas_test fmpc-server)
endif()
