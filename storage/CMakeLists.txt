# storage/: the one SQLite file (historian samples, models, versioned rule sets). Plain C++ types
# at the boundary; no gRPC or protobuf here.
fmpc_library(fmpc_storage
  SOURCES
    internal/reader_pool.cc
    internal/sample_tail.cc
    internal/schema.cc
    internal/sqlite.cc
    internal/writer.cc
    rebuild_locks.cc
    rule_set_repository.cc
    sample_store.cc
    sqlite_moves.cc
    sqlite_rule_sets.cc
    sqlite_store.cc
  DEPS fmpc_base fmpc_timeseries SQLite::SQLite3 absl::status absl::statusor absl::strings absl::synchronization
       absl::time absl::flat_hash_map absl::node_hash_map Threads::Threads)

# The in-memory fake of the same contract, for tests only (tests/storage checks it against the
# real store).
if(FMPC_BUILD_TESTS)
  fmpc_library(fmpc_storage_testing SOURCES testing/memory_store.cc DEPS fmpc_storage)
endif()

# The same contract on PostgreSQL (storage/postgres/pg_store.h).
add_subdirectory(postgres)
