# storage/postgres/: the Store on PostgreSQL (libpq), for replicated servers on one database.
fmpc_library(fmpc_storage_postgres
  SOURCES
    internal/pg.cc
    internal/pg_pool.cc
    internal/pg_samples.cc
    internal/pg_schema.cc
    internal/pg_writer.cc
    pg_rule_sets.cc
    pg_store.cc
  DEPS fmpc_storage PkgConfig::LIBPQ absl::status absl::statusor absl::strings
       absl::synchronization absl::time absl::flat_hash_map Threads::Threads)
