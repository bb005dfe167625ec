// Opening the file: schema creation, migrations through user_version, and the clear errors for
// a newer, foreign, corrupt, read-only, locked or already-owned file.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <memory>
#include <string>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "storage/internal/schema.h"
#include "storage/internal/sqlite.h"
#include "storage/sqlite_store.h"
#include "testing/temp_dir.h"

namespace fmpc {
namespace {

using internal::SqliteDb;
using ::testing::HasSubstr;

class StoreOpenTest : public ::testing::Test {
 protected:
  SqliteStoreOptions Options() {
    SqliteStoreOptions o;
    o.path = dir_.File("fmpc.db");
    o.busy_timeout_ms = 100;
    return o;
  }
  SqliteDb Raw(int flags = SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE) {
    absl::StatusOr<SqliteDb> db = SqliteDb::Open(dir_.File("fmpc.db"), flags, 100);
    EXPECT_TRUE(db.ok()) << db.status();
    return db.ok() ? *std::move(db) : SqliteDb();
  }
  void CreateStoreAndClose() {
    absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(Options());
    ASSERT_TRUE(store.ok()) << store.status();
  }

  testing::TempDir dir_;
};

TEST_F(StoreOpenTest, NewFileGetsCurrentSchemaInWalMode) {
  absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(Options());
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ((*store)->SchemaVersion().value(), internal::kSchemaVersion);
  store->reset();
  SqliteDb raw = Raw();
  EXPECT_EQ(raw.QueryInt64("PRAGMA application_id").value(), internal::kApplicationId);
  absl::StatusOr<internal::SqliteStmt> mode = raw.Prepare("PRAGMA journal_mode");
  ASSERT_TRUE(mode.ok());
  ASSERT_TRUE(mode->Step().value());
  EXPECT_EQ(mode->ColumnText(0), "wal");
}

TEST_F(StoreOpenTest, MigratesAVersionOneFileKeepingItsSamples) {
  {
    SqliteDb raw = Raw();
    ASSERT_TRUE(internal::MigrateSchema(raw, 1).ok());
    ASSERT_EQ(raw.QueryInt64("PRAGMA user_version").value(), 1);
    ASSERT_TRUE(raw.Exec("INSERT INTO tags(id, name, unit, created_us) VALUES(1, 'y', 'K', 5);"
                         "INSERT INTO samples VALUES(1, 100, 2.5, 0);",
                         "seed v1")
                    .ok());
    // Version 1 has no models table yet.
    EXPECT_FALSE(raw.Exec("SELECT * FROM models", "probe").ok());
  }
  absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(Options());
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ((*store)->SchemaVersion().value(), internal::kSchemaVersion);
  SampleQuery q;
  q.tags = {"y"};
  absl::StatusOr<std::vector<TagSeries>> series = (*store)->Query(q);
  ASSERT_TRUE(series.ok()) << series.status();
  ASSERT_EQ((*series)[0].points.size(), 1u);
  EXPECT_EQ((*series)[0].points[0].value, 2.5);
  EXPECT_TRUE((*store)->CreateModel("m", "spec", {}).ok());
}

// A file written before validation existed keeps its rule sets; they read back with no ARX, no
// local model network and no validation report.
TEST_F(StoreOpenTest, MigratesAVersionTwoFileKeepingItsRuleSets) {
  {
    absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(Options());
    ASSERT_TRUE(store.ok()) << store.status();
  }
  {
    SqliteDb raw = Raw();
    // Back to the version-2 layout: the file as an older binary left it.
    ASSERT_TRUE(
        raw.Exec("DROP TABLE moves;"
                 "ALTER TABLE rule_sets DROP COLUMN lmn_blob;"
                 "ALTER TABLE rule_sets DROP COLUMN arx_blob;"
                 "ALTER TABLE rule_sets DROP COLUMN validation;"
                 "PRAGMA user_version = 2;"
                 "INSERT INTO models(id, name, spec, created_us, updated_us, active_version)"
                 " VALUES(1, 'm', x'00', 1, 1, 1);"
                 "INSERT INTO rule_sets VALUES(1, 1, 2, 2, 0, 10, 5, 5, 3, 0, 1.5, 100, 50,"
                 " 0.1, 10, 1, x'0102', x'0304');",
                 "seed v2")
            .ok());
  }
  absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(Options());
  ASSERT_TRUE(store.ok()) << store.status();
  EXPECT_EQ((*store)->SchemaVersion().value(), internal::kSchemaVersion);
  absl::StatusOr<RuleSet> set = (*store)->GetRuleSet("m", 1);
  ASSERT_TRUE(set.ok()) << set.status();
  EXPECT_EQ(set->r_blob, "\x01\x02");
  EXPECT_EQ(set->s_blob, "\x03\x04");
  EXPECT_TRUE(set->arx_blob.empty());
  EXPECT_TRUE(set->lmn_blob.empty());
  EXPECT_TRUE(set->info.validation.empty());
  EXPECT_EQ(set->info.stats.fractal_rule_count, 3);
  EXPECT_TRUE(set->info.active);
}

TEST_F(StoreOpenTest, FileFromANewerBinaryIsRefused) {
  CreateStoreAndClose();
  {
    SqliteDb raw = Raw();
    ASSERT_TRUE(raw.Exec("PRAGMA user_version = 99", "bump").ok());
  }
  absl::Status s = SqliteStore::Open(Options()).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(s.message()),
              HasSubstr(absl::StrCat("schema version 99 is newer than this binary supports (",
                                     internal::kSchemaVersion, ")")));
  EXPECT_THAT(std::string(s.message()), HasSubstr("fmpc.db"));
  SqliteDb raw = Raw();  // Refusing did not touch the file.
  EXPECT_EQ(raw.QueryInt64("PRAGMA user_version").value(), 99);
}

TEST_F(StoreOpenTest, FileOfAnotherApplicationIsRefused) {
  {
    SqliteDb raw = Raw();
    ASSERT_TRUE(raw.Exec("PRAGMA application_id = 12345; CREATE TABLE t(x)", "foreign").ok());
  }
  absl::Status s = SqliteStore::Open(Options()).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(s.message()), HasSubstr("not an fmpc database"));
}

TEST_F(StoreOpenTest, GarbageFileIsDataLoss) {
  {
    std::ofstream out(dir_.File("fmpc.db"), std::ios::binary);
    for (int i = 0; i < 1000; ++i) out << "this is not a database ";
  }
  absl::Status s = SqliteStore::Open(Options()).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kDataLoss) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("fmpc.db"));
}

TEST_F(StoreOpenTest, LockedFileIsUnavailableWithAClearMessage) {
  CreateStoreAndClose();
  SqliteDb holder = Raw();
  ASSERT_TRUE(holder.Exec("PRAGMA locking_mode = EXCLUSIVE; BEGIN EXCLUSIVE;", "lock").ok());
  absl::Status s = SqliteStore::Open(Options()).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kUnavailable) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr("locked by another connection or process"));
  EXPECT_THAT(std::string(s.message()), HasSubstr("100 ms"));
  ASSERT_TRUE(holder.Exec("COMMIT", "unlock").ok());
}

TEST_F(StoreOpenTest, SecondStoreOnTheSameFileIsRefused) {
  absl::StatusOr<std::unique_ptr<SqliteStore>> first = SqliteStore::Open(Options());
  ASSERT_TRUE(first.ok()) << first.status();
  absl::Status s = SqliteStore::Open(Options()).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(s.message()), HasSubstr("already open for writing"));
  first->reset();
  EXPECT_TRUE(SqliteStore::Open(Options()).ok());  // The lock goes with the store.
}

// Opens the store in a child that drops root (root ignores file modes) and returns
// "<code> <message>" of the result.
std::string OpenAsUnprivileged(const SqliteStoreOptions& options) {
  int fds[2];
  if (::pipe(fds) != 0) return "pipe failed";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    if (::geteuid() == 0 && (::setgid(65534) != 0 || ::setuid(65534) != 0)) ::_exit(3);
    const absl::Status s = SqliteStore::Open(options).status();
    const std::string report =
        std::to_string(static_cast<int>(s.code())) + " " + std::string(s.message());
    (void)!::write(fds[1], report.data(), report.size());
    ::_exit(0);
  }
  ::close(fds[1]);
  std::string report;
  char buf[512];
  for (ssize_t n; (n = ::read(fds[0], buf, sizeof buf)) > 0;) {
    report.append(buf, static_cast<size_t>(n));
  }
  ::close(fds[0]);
  int wstatus = 0;
  ::waitpid(pid, &wstatus, 0);
  if (!WIFEXITED(wstatus) || WEXITSTATUS(wstatus) != 0) return "child failed to drop root";
  return report;
}

const std::string kPermissionDenied =
    std::to_string(static_cast<int>(absl::StatusCode::kPermissionDenied));

TEST_F(StoreOpenTest, ReadOnlyFileIsPermissionDenied) {
  CreateStoreAndClose();
  ASSERT_EQ(::chmod(dir_.path().c_str(), 0777), 0);  // The directory stays writable.
  ASSERT_EQ(::chmod(dir_.File("fmpc.db").c_str(), 0444), 0);
  ASSERT_EQ(::chmod(dir_.File("fmpc.db.lock").c_str(), 0444), 0);
  const std::string report = OpenAsUnprivileged(Options());
  EXPECT_EQ(report.substr(0, report.find(' ')), kPermissionDenied) << report;
  EXPECT_THAT(report, HasSubstr("file is read-only")) << report;
  EXPECT_THAT(report, HasSubstr("fmpc.db"));
}

TEST_F(StoreOpenTest, ReadOnlyDirectoryIsPermissionDenied) {
  CreateStoreAndClose();
  // The file is writable but its directory is not: the -wal and -shm files cannot be created.
  ASSERT_EQ(::chmod(dir_.File("fmpc.db").c_str(), 0666), 0);
  ASSERT_EQ(::chmod(dir_.path().c_str(), 0555), 0);
  const std::string report = OpenAsUnprivileged(Options());
  ASSERT_EQ(::chmod(dir_.path().c_str(), 0755), 0);
  RecordProperty("message", report);
  EXPECT_EQ(report.substr(0, report.find(' ')), kPermissionDenied) << report;
  EXPECT_THAT(report, HasSubstr("read-only"));
  EXPECT_THAT(report, HasSubstr("fmpc.db"));
}

TEST_F(StoreOpenTest, MissingFileWithoutCreateIsRefused) {
  SqliteStoreOptions o = Options();
  o.create_if_missing = false;
  absl::Status s = SqliteStore::Open(o).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(s.message()), HasSubstr("does not exist"));
}

TEST_F(StoreOpenTest, BadOptionsNameTheField) {
  SqliteStoreOptions o = Options();
  o.reader_connections = 0;
  EXPECT_THAT(std::string(SqliteStore::Open(o).status().message()),
              HasSubstr("reader_connections"));
  o = Options();
  o.path = "";
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("path"));
  o = Options();
  o.max_queued_samples = 0;
  EXPECT_THAT(std::string(o.Validate().message()), HasSubstr("max_queued_samples"));
  EXPECT_TRUE(Options().Validate().ok());
}

}  // namespace
}  // namespace fmpc
