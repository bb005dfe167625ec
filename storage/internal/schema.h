// The SQLite schema and its migrations (docs/STORAGE.md has the tables and the rules).
//
// PRAGMA user_version holds the schema version; migration step i (1-based) takes a file from
// version i−1 to i inside one transaction that also sets user_version, so a crash mid-migration
// leaves the file at the old version. PRAGMA application_id marks the file as fmpc's.
#ifndef FMPC_STORAGE_INTERNAL_SCHEMA_H_
#define FMPC_STORAGE_INTERNAL_SCHEMA_H_

#include <cstdint>

#include "absl/status/status.h"
#include "storage/internal/sqlite.h"

namespace fmpc::internal {

// The version this binary writes. Append a step to kMigrations (schema.cc) to raise it; never
// edit a released step.
inline constexpr int kSchemaVersion = 5;
// 'FMPC' in ASCII.
inline constexpr int64_t kApplicationId = 0x464D5043;

// Brings the file on `db` (a writable connection) to `target_version` (<= kSchemaVersion).
// Errors: FAILED_PRECONDITION when the file's version is newer than kSchemaVersion ("schema
// version 9 is newer than this binary supports (2)") or the file belongs to another application;
// SQLite errors as mapped by SqliteError.
absl::Status MigrateSchema(SqliteDb& db, int target_version = kSchemaVersion);

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_INTERNAL_SCHEMA_H_
