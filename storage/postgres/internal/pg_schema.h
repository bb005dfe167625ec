// The PostgreSQL schema and its migrations, numbered like SQLite's: a database records the
// newest step applied (table fmpc_meta, key schema_version) and Open applies the missing ones in
// order, each in its own transaction, under an advisory lock so that replicas starting together
// migrate once.
#ifndef FMPC_STORAGE_POSTGRES_INTERNAL_PG_SCHEMA_H_
#define FMPC_STORAGE_POSTGRES_INTERNAL_PG_SCHEMA_H_

#include <cstdint>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "storage/postgres/internal/pg.h"

namespace fmpc::internal {

inline constexpr int kPgSchemaVersion = 1;
// First key of every advisory lock the store takes ('FMPC'), so they never meet another
// application's locks on a shared server; the second key says what is locked.
inline constexpr int32_t kPgLockSpace = 0x464d5043;
inline constexpr int32_t kPgMigrationLock = 0;
inline constexpr int32_t kPgPartitionLock = 1;
// Rebuild locks use (kPgRebuildLockSpace, model id).
inline constexpr int32_t kPgRebuildLockSpace = 0x464d5044;

// Brings the database to kPgSchemaVersion. `partition_us` is recorded by the first migration and
// kept for the life of the database (partitions of two widths would overlap); returns the
// recorded width. FAILED_PRECONDITION when the schema is newer than this binary.
absl::StatusOr<int64_t> MigratePgSchema(PgConn& conn, int64_t partition_us);

absl::StatusOr<int64_t> PgSchemaVersion(PgConn& conn);

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_POSTGRES_INTERNAL_PG_SCHEMA_H_
