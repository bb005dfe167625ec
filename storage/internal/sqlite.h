// RAII wrappers for one SQLite connection (sqlite3*) and one prepared statement (sqlite3_stmt*).
//
// Copy is deleted, move is allowed; the destructor finalizes / closes. Every value reaches SQL
// through a bound parameter (BindInt64/BindDouble/BindText/BindBlob); Exec() is for fixed
// schema and PRAGMA text only, never for text built from input.
//
// Thread-safety: a SqliteDb and its statements belong to one thread at a time (connections are
// opened with SQLITE_OPEN_NOMUTEX; the owner serializes use). Statements must be destroyed
// before their connection.
//
// Errors: every failing call returns an absl::Status whose message is
// "<context>: <sqlite message> (<SQLITE_CODE name>)", with the code mapped by SqliteCodeToStatus.
#ifndef FMPC_STORAGE_INTERNAL_SQLITE_H_
#define FMPC_STORAGE_INTERNAL_SQLITE_H_

#include <sqlite3.h>

#include <cstdint>
#include <string>
#include <string_view>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace fmpc::internal {

// Debian's abseil is built with ABSL_OPTION_USE_STD_STRING_VIEW 0, so absl::string_view is its
// own type: StrCat and heterogeneous hash lookups need this conversion from std::string_view.
inline absl::string_view AbslView(std::string_view s) { return {s.data(), s.size()}; }

// Maps an SQLite result code (primary or extended) to an absl code: BUSY/LOCKED → UNAVAILABLE,
// READONLY/PERM/AUTH → PERMISSION_DENIED, CANTOPEN → FAILED_PRECONDITION,
// FULL → RESOURCE_EXHAUSTED, CORRUPT/NOTADB → DATA_LOSS, CONSTRAINT → ALREADY_EXISTS,
// everything else → INTERNAL.
absl::StatusCode SqliteCodeToStatusCode(int sqlite_code);
absl::Status SqliteError(int sqlite_code, sqlite3* db, std::string_view context);

class SqliteStmt {
 public:
  SqliteStmt() = default;
  SqliteStmt(sqlite3_stmt* stmt, sqlite3* db) : stmt_(stmt), db_(db) {}
  ~SqliteStmt();
  SqliteStmt(const SqliteStmt&) = delete;
  SqliteStmt& operator=(const SqliteStmt&) = delete;
  SqliteStmt(SqliteStmt&& other) noexcept;
  SqliteStmt& operator=(SqliteStmt&& other) noexcept;

  bool valid() const { return stmt_ != nullptr; }

  // Parameters are 1-based. Text and blobs are bound SQLITE_STATIC: the bytes must stay alive
  // until the statement is reset (every caller binds and steps in one scope).
  absl::Status BindInt64(int index, int64_t value);
  absl::Status BindDouble(int index, double value);  // NaN is stored as NULL by SQLite.
  absl::Status BindText(int index, std::string_view value);
  absl::Status BindBlob(int index, std::string_view bytes);
  absl::Status BindNull(int index);

  // Advances: true when a row is available, false when the statement is done.
  absl::StatusOr<bool> Step();
  // Steps a statement that returns no rows (INSERT/UPDATE/DELETE/DDL) to completion.
  absl::Status Run();
  // Resets the statement and clears its bindings, ending any implicit read transaction it held
  // (required for read-your-writes on reader connections).
  void Reset();

  int64_t ColumnInt64(int col) const;
  double ColumnDouble(int col) const;  // NULL reads as NaN.
  bool ColumnIsNull(int col) const;
  std::string ColumnText(int col) const;
  std::string ColumnBlob(int col) const;

 private:
  sqlite3_stmt* stmt_ = nullptr;
  sqlite3* db_ = nullptr;  // Not owned; for error messages.
};

// Resets a statement when the scope ends, whichever way it ends.
class ScopedReset {
 public:
  explicit ScopedReset(SqliteStmt& stmt) : stmt_(stmt) {}
  ~ScopedReset() { stmt_.Reset(); }
  ScopedReset(const ScopedReset&) = delete;
  ScopedReset& operator=(const ScopedReset&) = delete;

 private:
  SqliteStmt& stmt_;
};

class SqliteDb {
 public:
  // Opens `path` with sqlite3_open_v2 `flags` (SQLITE_OPEN_NOMUTEX is always added) and sets
  // the busy timeout. Errors: the mapped SQLite error, context "database '<path>'".
  static absl::StatusOr<SqliteDb> Open(const std::string& path, int flags, int busy_timeout_ms);

  SqliteDb() = default;
  ~SqliteDb();
  SqliteDb(const SqliteDb&) = delete;
  SqliteDb& operator=(const SqliteDb&) = delete;
  SqliteDb(SqliteDb&& other) noexcept;
  SqliteDb& operator=(SqliteDb&& other) noexcept;

  sqlite3* get() const { return db_; }
  const std::string& path() const { return path_; }

  // Runs fixed SQL text (no parameters, may hold several statements).
  absl::Status Exec(std::string_view sql, std::string_view context);
  absl::StatusOr<SqliteStmt> Prepare(std::string_view sql);
  // Runs a statement returning one integer (e.g. "PRAGMA user_version").
  absl::StatusOr<int64_t> QueryInt64(std::string_view sql);
  // The error of the last failed call on this connection, with `context`.
  absl::Status LastError(int sqlite_code, std::string_view context) const;

 private:
  SqliteDb(sqlite3* db, std::string path) : db_(db), path_(std::move(path)) {}
  void Close();

  sqlite3* db_ = nullptr;
  std::string path_;
};

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_INTERNAL_SQLITE_H_
