// The SQLite RAII wrappers and the writer thread: ownership rules, bound values, and that an
// operation failing inside a group transaction rolls back alone while the others commit.
#include "storage/internal/writer.h"

#include <atomic>
#include <cmath>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "absl/synchronization/notification.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "storage/internal/sqlite.h"
#include "testing/temp_dir.h"

namespace fmpc::internal {
namespace {

using ::testing::HasSubstr;

static_assert(!std::is_copy_constructible_v<SqliteDb> && !std::is_copy_assignable_v<SqliteDb>);
static_assert(std::is_nothrow_move_constructible_v<SqliteDb>);
static_assert(!std::is_copy_constructible_v<SqliteStmt> && !std::is_copy_assignable_v<SqliteStmt>);
static_assert(std::is_nothrow_move_constructible_v<SqliteStmt>);

SqliteDb OpenDb(const std::string& path) {
  absl::StatusOr<SqliteDb> db =
      SqliteDb::Open(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, 1000);
  EXPECT_TRUE(db.ok()) << db.status();
  return db.ok() ? *std::move(db) : SqliteDb();
}

TEST(SqliteWrapper, BoundValuesRoundTripIncludingNaNAndBinaryText) {
  testing::TempDir dir;
  SqliteDb db = OpenDb(dir.File("w.db"));
  ASSERT_TRUE(db.Exec("CREATE TABLE t(i INTEGER, d REAL, s TEXT, b BLOB)", "create").ok());
  absl::StatusOr<SqliteStmt> insert = db.Prepare("INSERT INTO t VALUES(?1, ?2, ?3, ?4)");
  ASSERT_TRUE(insert.ok()) << insert.status();
  const std::string text = "it's; DROP TABLE t; --";  // Bound, so harmless.
  const std::string blob("\0\1\2", 3);
  ASSERT_TRUE(insert->BindInt64(1, std::numeric_limits<int64_t>::min()).ok());
  ASSERT_TRUE(insert->BindDouble(2, std::nan("")).ok());
  ASSERT_TRUE(insert->BindText(3, text).ok());
  ASSERT_TRUE(insert->BindBlob(4, blob).ok());
  ASSERT_TRUE(insert->Run().ok());
  insert->Reset();
  absl::StatusOr<SqliteStmt> select = db.Prepare("SELECT i, d, s, b, d IS NULL FROM t");
  ASSERT_TRUE(select.ok());
  ASSERT_TRUE(select->Step().value());
  EXPECT_EQ(select->ColumnInt64(0), std::numeric_limits<int64_t>::min());
  EXPECT_TRUE(std::isnan(select->ColumnDouble(1)));
  EXPECT_EQ(select->ColumnText(2), text);
  EXPECT_EQ(select->ColumnBlob(3), blob);
  EXPECT_EQ(select->ColumnInt64(4), 1);  // NaN is stored as NULL.
  EXPECT_FALSE(select->Step().value());
}

TEST(SqliteWrapper, ErrorsNameTheContextAndMapCodes) {
  testing::TempDir dir;
  SqliteDb db = OpenDb(dir.File("w.db"));
  absl::StatusOr<SqliteStmt> bad = db.Prepare("SELECT * FROM missing_table");
  ASSERT_FALSE(bad.ok());
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("missing_table"));
  ASSERT_TRUE(db.Exec("CREATE TABLE u(k INTEGER PRIMARY KEY)", "create").ok());
  ASSERT_TRUE(db.Exec("INSERT INTO u VALUES(1)", "first").ok());
  absl::Status dup = db.Exec("INSERT INTO u VALUES(1)", "second insert");
  EXPECT_EQ(dup.code(), absl::StatusCode::kAlreadyExists);
  EXPECT_THAT(std::string(dup.message()), HasSubstr("second insert"));
  EXPECT_EQ(SqliteCodeToStatusCode(SQLITE_BUSY), absl::StatusCode::kUnavailable);
  EXPECT_EQ(SqliteCodeToStatusCode(SQLITE_FULL), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(SqliteCodeToStatusCode(SQLITE_READONLY_DBMOVED), absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(SqliteCodeToStatusCode(SQLITE_NOTADB), absl::StatusCode::kDataLoss);
}

TEST(SqliteWrapper, MovedFromHandlesAreEmptyAndSafeToDestroy) {
  testing::TempDir dir;
  SqliteDb db = OpenDb(dir.File("w.db"));
  absl::StatusOr<SqliteStmt> stmt = db.Prepare("SELECT 1");
  ASSERT_TRUE(stmt.ok());
  SqliteStmt moved = *std::move(stmt);
  EXPECT_TRUE(moved.valid());
  SqliteStmt target;
  target = std::move(moved);
  EXPECT_TRUE(target.valid());
  EXPECT_FALSE(moved.valid());  // NOLINT(bugprone-use-after-move): checking the moved-from state.
  SqliteDb other = std::move(db);
  EXPECT_NE(other.get(), nullptr);
  EXPECT_EQ(db.get(), nullptr);  // NOLINT(bugprone-use-after-move)
}

TEST(Writer, FailingOperationRollsBackAloneAndOthersCommit) {
  testing::TempDir dir;
  const std::string path = dir.File("w.db");
  {
    SqliteDb db = OpenDb(path);
    ASSERT_TRUE(
        db.Exec("PRAGMA journal_mode = WAL; CREATE TABLE t(k INTEGER PRIMARY KEY)", "init").ok());
  }
  constexpr int kOps = 200;
  std::atomic<int> finished{0};
  std::vector<absl::Status> results(kOps);
  {
    Writer writer(OpenDb(path), WriterOptions{});
    for (int k = 0; k < kOps; ++k) {
      writer.Submit(
          [k](WriteContext& ctx) -> absl::Status {
            absl::StatusOr<SqliteStmt*> insert = ctx.Stmt("INSERT INTO t VALUES(?1)");
            if (!insert.ok()) return insert.status();
            ScopedReset reset(**insert);
            if (absl::Status s = (*insert)->BindInt64(1, k); !s.ok()) return s;
            if (absl::Status s = (*insert)->Run(); !s.ok()) return s;
            // Every third operation fails after writing: its row must not survive.
            if (k % 3 == 0) return absl::InvalidArgumentError("op " + std::to_string(k));
            return absl::OkStatus();
          },
          1, absl::Seconds(10),
          [&results, &finished, k](absl::Status s) {
            results[static_cast<size_t>(k)] = std::move(s);
            ++finished;
          });
    }
  }  // The destructor commits everything queued before it returns.
  EXPECT_EQ(finished.load(), kOps);
  SqliteDb check = OpenDb(path);
  for (int k = 0; k < kOps; ++k) {
    absl::StatusOr<SqliteStmt> q = check.Prepare("SELECT count(*) FROM t WHERE k = ?1");
    ASSERT_TRUE(q.ok());
    ASSERT_TRUE(q->BindInt64(1, k).ok());
    ASSERT_TRUE(q->Step().value());
    const bool should_fail = k % 3 == 0;
    EXPECT_EQ(results[static_cast<size_t>(k)].ok(), !should_fail) << k;
    EXPECT_EQ(q->ColumnInt64(0), should_fail ? 0 : 1) << k;
  }
}

TEST(Writer, RunReturnsOnlyAfterCommitVisibleToAnotherConnection) {
  testing::TempDir dir;
  const std::string path = dir.File("w.db");
  {
    SqliteDb db = OpenDb(path);
    ASSERT_TRUE(db.Exec("PRAGMA journal_mode = WAL; CREATE TABLE t(k INTEGER)", "init").ok());
  }
  Writer writer(OpenDb(path), WriterOptions{});
  SqliteDb reader = OpenDb(path);
  for (int k = 1; k <= 20; ++k) {
    absl::Status s = writer.Run(
        [](WriteContext& ctx) { return ctx.db().Exec("INSERT INTO t VALUES(1)", "insert"); }, 1);
    ASSERT_TRUE(s.ok()) << s;
    EXPECT_EQ(reader.QueryInt64("SELECT count(*) FROM t").value(), k);
  }
  EXPECT_EQ(writer.stats().transactions, 20);
  EXPECT_EQ(writer.stats().failed_commits, 0);
}

}  // namespace
}  // namespace fmpc::internal
