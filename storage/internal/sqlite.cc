#include "storage/internal/sqlite.h"

#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/statvfs.h>

#include <limits>
#include <mutex>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"

namespace fmpc::internal {
namespace {

// Why `path` cannot grow, or "" when it can: the file system (nearly) full, or the database or
// its WAL at the process's RLIMIT_FSIZE.
std::string DescribeSpaceShortage(const std::string& path) {
  constexpr unsigned long long kSlack = 1 << 20;  // a failed write may have wanted this much
  const std::string dir =
      path.substr(0, path.find_last_of('/') == std::string::npos ? 0 : path.find_last_of('/') + 1);
  struct statvfs fs {};
  if (::statvfs(dir.empty() ? "." : dir.c_str(), &fs) == 0) {
    const unsigned long long free_bytes =
        static_cast<unsigned long long>(fs.f_bavail) * fs.f_frsize;
    if (free_bytes < kSlack) {
      return absl::StrCat("the file system holding '", path, "' is full (", free_bytes,
                          " bytes free)");
    }
  }
  rlimit limit{};
  if (::getrlimit(RLIMIT_FSIZE, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY) {
    for (const std::string& f : {path, path + "-wal"}) {
      struct stat st {};
      if (::stat(f.c_str(), &st) == 0 && static_cast<unsigned long long>(st.st_size) + kSlack >
                                             static_cast<unsigned long long>(limit.rlim_cur)) {
        return absl::StrCat("'", f, "' reached the process's file size limit (RLIMIT_FSIZE ",
                            static_cast<unsigned long long>(limit.rlim_cur), " bytes)");
      }
    }
  }
  return "";
}

}  // namespace

absl::StatusCode SqliteCodeToStatusCode(int sqlite_code) {
  switch (sqlite_code & 0xff) {
    case SQLITE_OK:
      return absl::StatusCode::kOk;
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return absl::StatusCode::kUnavailable;
    case SQLITE_READONLY:
    case SQLITE_PERM:
    case SQLITE_AUTH:
      return absl::StatusCode::kPermissionDenied;
    case SQLITE_CANTOPEN:
      return absl::StatusCode::kFailedPrecondition;
    case SQLITE_FULL:
      return absl::StatusCode::kResourceExhausted;
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return absl::StatusCode::kDataLoss;
    case SQLITE_CONSTRAINT:
      return absl::StatusCode::kAlreadyExists;
    default:
      return absl::StatusCode::kInternal;
  }
}

absl::Status SqliteError(int sqlite_code, sqlite3* db, std::string_view context) {
  // sqlite3_errmsg describes the most recent failure on the connection, which is the one being
  // reported because every wrapper call converts its error immediately.
  const char* detail = db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(sqlite_code);
  absl::StatusCode code = SqliteCodeToStatusCode(sqlite_code);
  std::string cause;
  const int primary = sqlite_code & 0xff;
  if (primary == SQLITE_FULL || sqlite_code == SQLITE_IOERR_WRITE ||
      sqlite_code == SQLITE_IOERR_TRUNCATE) {
    // A write that hit a full file system (ENOSPC), a quota (EDQUOT) or the process's file size
    // limit (EFBIG, RLIMIT_FSIZE) reaches us as SQLITE_IOERR_WRITE or SQLITE_FULL. SQLite's
    // errno is read after the fact and often lost, so look at the file system itself.
    const char* file = db != nullptr ? sqlite3_db_filename(db, "main") : nullptr;
    const std::string space = file != nullptr ? DescribeSpaceShortage(file) : std::string();
    if (!space.empty()) {
      code = absl::StatusCode::kResourceExhausted;
      cause = absl::StrCat("; out of space: ", space,
                           "; nothing of this write was kept, writes succeed again once space is "
                           "freed");
    } else if (primary == SQLITE_FULL) {
      cause = "; out of space: the disk is full or the database reached its size cap";
    } else {
      // A write failed for another reason (EIO, …): the storage is unavailable, not our bug.
      code = absl::StatusCode::kUnavailable;
      cause = "; the database file could not be written (I/O error)";
    }
  } else if (primary == SQLITE_IOERR) {
    // fsync, read, lock or another I/O failure of the disk underneath: the storage is
    // unavailable, not the request bad; it may pass once the device recovers.
    code = absl::StatusCode::kUnavailable;
    cause = sqlite_code == SQLITE_IOERR_FSYNC
                ? "; the database file could not be synced to disk (I/O error); the write was "
                  "not acknowledged"
                : "; the database file could not be read or written (I/O error)";
  }
  return absl::Status(
      code, absl::StrCat(AbslView(context), ": ", detail, " (", sqlite3_errstr(sqlite_code),
                         ", code ", sqlite_code, ")", cause));
}

SqliteStmt::~SqliteStmt() { sqlite3_finalize(stmt_); }

SqliteStmt::SqliteStmt(SqliteStmt&& other) noexcept
    : stmt_(std::exchange(other.stmt_, nullptr)), db_(std::exchange(other.db_, nullptr)) {}

SqliteStmt& SqliteStmt::operator=(SqliteStmt&& other) noexcept {
  if (this != &other) {
    sqlite3_finalize(stmt_);
    stmt_ = std::exchange(other.stmt_, nullptr);
    db_ = std::exchange(other.db_, nullptr);
  }
  return *this;
}

namespace {
absl::Status BindResult(int rc, sqlite3* db, int index) {
  if (rc == SQLITE_OK) return absl::OkStatus();
  return SqliteError(rc, db, absl::StrCat("bind parameter ", index));
}
}  // namespace

absl::Status SqliteStmt::BindInt64(int index, int64_t value) {
  return BindResult(sqlite3_bind_int64(stmt_, index, value), db_, index);
}

absl::Status SqliteStmt::BindDouble(int index, double value) {
  return BindResult(sqlite3_bind_double(stmt_, index, value), db_, index);
}

absl::Status SqliteStmt::BindText(int index, std::string_view value) {
  return BindResult(
      sqlite3_bind_text64(stmt_, index, value.data(), value.size(), SQLITE_STATIC, SQLITE_UTF8),
      db_, index);
}

absl::Status SqliteStmt::BindBlob(int index, std::string_view bytes) {
  // A zero-length blob needs a non-null pointer, or SQLite stores NULL instead of X''.
  const char* data = bytes.empty() ? "" : bytes.data();
  return BindResult(sqlite3_bind_blob64(stmt_, index, data, bytes.size(), SQLITE_STATIC), db_,
                    index);
}

absl::Status SqliteStmt::BindNull(int index) {
  return BindResult(sqlite3_bind_null(stmt_, index), db_, index);
}

absl::StatusOr<bool> SqliteStmt::Step() {
  const int rc = sqlite3_step(stmt_);
  if (rc == SQLITE_ROW) return true;
  if (rc == SQLITE_DONE) return false;
  return SqliteError(rc, db_, absl::StrCat("step '", sqlite3_sql(stmt_), "'"));
}

absl::Status SqliteStmt::Run() {
  absl::StatusOr<bool> row = Step();
  while (row.ok() && *row) row = Step();
  return row.status();
}

void SqliteStmt::Reset() {
  if (stmt_ == nullptr) return;
  // The result of sqlite3_reset repeats the last step's error, already reported by Step().
  sqlite3_reset(stmt_);
  sqlite3_clear_bindings(stmt_);
}

int64_t SqliteStmt::ColumnInt64(int col) const { return sqlite3_column_int64(stmt_, col); }

double SqliteStmt::ColumnDouble(int col) const {
  if (ColumnIsNull(col)) return std::numeric_limits<double>::quiet_NaN();
  return sqlite3_column_double(stmt_, col);
}

bool SqliteStmt::ColumnIsNull(int col) const {
  return sqlite3_column_type(stmt_, col) == SQLITE_NULL;
}

std::string SqliteStmt::ColumnText(int col) const {
  const unsigned char* text = sqlite3_column_text(stmt_, col);
  const int size = sqlite3_column_bytes(stmt_, col);
  if (text == nullptr) return std::string();
  return std::string(reinterpret_cast<const char*>(text), static_cast<size_t>(size));
}

std::string SqliteStmt::ColumnBlob(int col) const {
  const void* data = sqlite3_column_blob(stmt_, col);
  const int size = sqlite3_column_bytes(stmt_, col);
  if (data == nullptr) return std::string();
  return std::string(static_cast<const char*>(data), static_cast<size_t>(size));
}

absl::StatusOr<SqliteDb> SqliteDb::Open(const std::string& path, int flags, int busy_timeout_ms) {
  sqlite3* raw = nullptr;
  const int rc = sqlite3_open_v2(path.c_str(), &raw, flags | SQLITE_OPEN_NOMUTEX, nullptr);
  SqliteDb db(raw, path);  // Owns the handle even when open failed (SQLite allocates one).
  if (rc != SQLITE_OK) {
    return SqliteError(rc, raw, absl::StrCat("database '", path, "': open"));
  }
  sqlite3_extended_result_codes(raw, 1);
  sqlite3_busy_timeout(raw, busy_timeout_ms);
  return db;
}

SqliteDb::~SqliteDb() { Close(); }

void SqliteDb::Close() {
  // close_v2 defers the close until every statement is finalized, so a misordered destruction
  // cannot leak the connection.
  if (db_ != nullptr) sqlite3_close_v2(db_);
  db_ = nullptr;
}

SqliteDb::SqliteDb(SqliteDb&& other) noexcept
    : db_(std::exchange(other.db_, nullptr)), path_(std::move(other.path_)) {}

SqliteDb& SqliteDb::operator=(SqliteDb&& other) noexcept {
  if (this != &other) {
    Close();
    db_ = std::exchange(other.db_, nullptr);
    path_ = std::move(other.path_);
  }
  return *this;
}

absl::Status SqliteDb::Exec(std::string_view sql, std::string_view context) {
  const std::string text(sql);
  const int rc = sqlite3_exec(db_, text.c_str(), nullptr, nullptr, nullptr);
  if (rc != SQLITE_OK) return SqliteError(rc, db_, context);
  return absl::OkStatus();
}

absl::StatusOr<SqliteStmt> SqliteDb::Prepare(std::string_view sql) {
  sqlite3_stmt* stmt = nullptr;
  const int rc = sqlite3_prepare_v3(db_, sql.data(), static_cast<int>(sql.size()),
                                    SQLITE_PREPARE_PERSISTENT, &stmt, nullptr);
  if (rc != SQLITE_OK) {
    return SqliteError(rc, db_, absl::StrCat("prepare '", AbslView(sql), "'"));
  }
  return SqliteStmt(stmt, db_);
}

absl::StatusOr<int64_t> SqliteDb::QueryInt64(std::string_view sql) {
  absl::StatusOr<SqliteStmt> stmt = Prepare(sql);
  if (!stmt.ok()) return stmt.status();
  absl::StatusOr<bool> row = stmt->Step();
  if (!row.ok()) return row.status();
  if (!*row) return absl::InternalError(absl::StrCat("'", AbslView(sql), "': returned no row"));
  return stmt->ColumnInt64(0);
}

absl::Status SqliteDb::LastError(int sqlite_code, std::string_view context) const {
  return SqliteError(sqlite_code, db_, context);
}

}  // namespace fmpc::internal
