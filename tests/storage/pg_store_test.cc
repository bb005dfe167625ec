// What only the PostgreSQL store has: crash recovery of the database server under a running store,
// several stores (replicas) on one database, rebuild locks across them, retention by partition,
// migrations. The shared contract runs in the parameterized suites (PgStore/…/postgresql).
#include "storage/postgres/pg_store.h"

#include <libpq-fe.h>

#include <atomic>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "storage/sqlite_store.h"
#include "testing/postgres.h"
#include "testing/store_backends.h"
#include "testing/temp_dir.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

std::unique_ptr<PgStore> MustOpen(const std::string& url, const std::string& replica,
                                  int partition_days = 30, int retention_days = 0) {
  PgStoreOptions options;
  options.url = url;
  options.replica_name = replica;
  options.partition_days = partition_days;
  options.retention_days = retention_days;
  absl::StatusOr<std::unique_ptr<PgStore>> store = PgStore::Open(options);
  EXPECT_TRUE(store.ok()) << store.status();
  return store.ok() ? *std::move(store) : nullptr;
}

std::vector<SampleBatch> Batch(const std::string& tag, int64_t first_us, int count,
                               int64_t step_us = 1) {
  std::vector<SampleBatch> b(1);
  for (int i = 0; i < count; ++i) {
    b[0].samples.push_back({tag, first_us + i * step_us, static_cast<double>(i), Quality::kGood});
  }
  return b;
}

size_t CountOf(SampleStore& store, const std::string& tag) {
  SampleQuery q;
  q.tags = {tag};
  absl::StatusOr<std::vector<TagSeries>> s = store.Query(q);
  EXPECT_TRUE(s.ok()) << s.status();
  return s.ok() ? s->front().points.size() : 0;
}

TEST(PgStore, AcknowledgedSurvivePostgresRestart) {
  std::unique_ptr<testing::OwnPostgres> cluster = testing::OwnPostgres::Start();
  if (cluster == nullptr) GTEST_SKIP() << testing::kNoPostgres;
  const std::string url = cluster->url();
  std::unique_ptr<PgStore> store = MustOpen(url, "a");
  ASSERT_NE(store, nullptr);
  ASSERT_TRUE(store->CreateModel("m", "spec", {}).ok());
  int acknowledged = 0;
  for (int call = 0; call < 20; ++call) {
    absl::StatusOr<IngestResult> r = store->Ingest(Batch("y", call * 100, 100));
    ASSERT_TRUE(r.ok()) << r.status();
    acknowledged += static_cast<int>(r->accepted);
  }
  // Immediate mode: no shutdown checkpoint, recovery replays the WAL as after a power cut.
  ASSERT_TRUE(cluster->Restart().ok());
  // The same store, its connections broken by the restart, reconnects and reads everything.
  EXPECT_EQ(CountOf(*store, "y"), static_cast<size_t>(acknowledged));
  absl::StatusOr<IngestResult> after = store->Ingest(Batch("y", 5000, 10));
  ASSERT_TRUE(after.ok()) << after.status();
  EXPECT_EQ(after->accepted, 10);
  EXPECT_TRUE(store->GetModel("m").ok());
  // And a new store (a restarted replica) sees the same.
  store.reset();
  std::unique_ptr<PgStore> again = MustOpen(url, "a");
  ASSERT_NE(again, nullptr);
  EXPECT_EQ(CountOf(*again, "y"), static_cast<size_t>(acknowledged + 10));
}

TEST(PgStore, ReplicasReadEachOthersWritesAndNeverShareAVersion) {
  std::optional<std::string> url = testing::FreshPostgresDatabase();
  if (!url) GTEST_SKIP() << testing::kNoPostgres;
  std::unique_ptr<PgStore> a = MustOpen(*url, "a");
  std::unique_ptr<PgStore> b = MustOpen(*url, "b");
  ASSERT_TRUE(a != nullptr && b != nullptr);
  ASSERT_TRUE(a->Ingest(Batch("y", 0, 50)).ok());
  EXPECT_EQ(CountOf(*b, "y"), 50u);  // An acknowledged ingest is committed: every replica reads it.
  ASSERT_TRUE(a->CreateModel("m", "spec", {}).ok());
  std::vector<int64_t> versions_a, versions_b;
  auto add = [](PgStore* store, std::vector<int64_t>* out) {
    for (int i = 0; i < 10; ++i) {
      NewRuleSet set;
      set.r_blob = "r" + std::to_string(i);
      absl::StatusOr<RuleSetInfo> info = store->AddRuleSet("m", set, true);
      if (info.ok()) out->push_back(info->version);
    }
  };
  std::thread ta(add, a.get(), &versions_a);
  std::thread tb(add, b.get(), &versions_b);
  ta.join();
  tb.join();
  std::vector<int64_t> all = versions_a;
  all.insert(all.end(), versions_b.begin(), versions_b.end());
  std::sort(all.begin(), all.end());
  ASSERT_EQ(all.size(), 20u);
  for (size_t i = 0; i < all.size(); ++i) EXPECT_EQ(all[i], static_cast<int64_t>(i + 1));
}

// Two replicas' writers meeting the same new keys in opposite orders (a DCS that sends again
// through the other replica): PostgreSQL may abort one as a deadlock; the writer runs that
// operation again, so no call fails and every key is stored once.
TEST(PgStore, ReplicasWritingTheSameKeysInOppositeOrdersAllSucceed) {
  std::optional<std::string> url = testing::FreshPostgresDatabase();
  if (!url) GTEST_SKIP() << testing::kNoPostgres;
  std::unique_ptr<PgStore> a = MustOpen(*url, "a");
  std::unique_ptr<PgStore> b = MustOpen(*url, "b");
  ASSERT_TRUE(a != nullptr && b != nullptr);
  constexpr int kRounds = 40;
  std::atomic<int> failures{0};
  auto writer = [&failures](PgStore* store, bool forward) {
    for (int round = 0; round < kRounds; ++round) {
      for (int k = 0; k < 2; ++k) {
        const std::string tag = ((k == 0) == forward) ? "x" : "y";
        std::vector<SampleBatch> batch = Batch(tag, round * 10, 10);
        store->IngestAsync(std::move(batch), [&failures](absl::StatusOr<IngestResult> r) {
          if (!r.ok()) {
            ++failures;
            ADD_FAILURE() << r.status();
          }
        });
      }
    }
  };
  std::thread ta(writer, a.get(), true);
  std::thread tb(writer, b.get(), false);
  ta.join();
  tb.join();
  // Closing commits what is queued and runs every callback.
  a.reset();
  b.reset();
  EXPECT_EQ(failures.load(), 0);
  std::unique_ptr<PgStore> reader = MustOpen(*url, "r");
  ASSERT_NE(reader, nullptr);
  EXPECT_EQ(CountOf(*reader, "x"), static_cast<size_t>(kRounds * 10));
  EXPECT_EQ(CountOf(*reader, "y"), static_cast<size_t>(kRounds * 10));
}

TEST(PgStore, RebuildLockIsHeldAcrossReplicasAndDiesWithItsHolder) {
  std::optional<std::string> url = testing::FreshPostgresDatabase();
  if (!url) GTEST_SKIP() << testing::kNoPostgres;
  std::unique_ptr<PgStore> a = MustOpen(*url, "replica-a");
  std::unique_ptr<PgStore> b = MustOpen(*url, "replica-b");
  ASSERT_TRUE(a != nullptr && b != nullptr);
  ASSERT_TRUE(a->CreateModel("m", "spec", {}).ok());
  ASSERT_TRUE(a->CreateModel("other", "spec", {}).ok());
  absl::StatusOr<std::unique_ptr<RebuildLease>> held = a->TryLockRebuild("m");
  ASSERT_TRUE(held.ok()) << held.status();
  absl::Status refused = b->TryLockRebuild("m").status();
  EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition) << refused;
  EXPECT_THAT(std::string(refused.message()), HasSubstr("replica 'replica-a'"));
  EXPECT_TRUE(b->TryLockRebuild("other").ok());  // One model's lock does not hold another.
  EXPECT_TRUE((*held)->StillHeld().ok());
  {
    // The session holding the lock ends (as a database restart or a cut link would end it):
    // the lease knows, and the model is free for the other replica.
    std::unique_ptr<PGconn, decltype(&PQfinish)> admin(PQconnectdb(url->c_str()), &PQfinish);
    PQclear(PQexec(admin.get(),
                   "SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE "
                   "application_name = 'replica-a' AND pid IN (SELECT pid FROM pg_locks WHERE "
                   "locktype = 'advisory')"));
  }
  absl::Status lost = (*held)->StillHeld();
  EXPECT_EQ(lost.code(), absl::StatusCode::kFailedPrecondition) << lost;
  EXPECT_THAT(std::string(lost.message()), HasSubstr("lost its lock"));
  absl::StatusOr<std::unique_ptr<RebuildLease>> taken_over = b->TryLockRebuild("m");
  ASSERT_TRUE(taken_over.ok()) << taken_over.status();
  taken_over->reset();
  held->reset();
  EXPECT_TRUE(b->TryLockRebuild("m").ok());  // Nothing held after a lease goes.
  // The holder's store going away (as its process dying does) frees the lock.
  absl::StatusOr<std::unique_ptr<RebuildLease>> again = a->TryLockRebuild("m");
  ASSERT_TRUE(again.ok());
  again->reset();
}

TEST(PgStore, RetentionDropsWholeOldPartitionsOnly) {
  std::optional<std::string> url = testing::FreshPostgresDatabase();
  if (!url) GTEST_SKIP() << testing::kNoPostgres;
  std::unique_ptr<PgStore> store = MustOpen(*url, "a", /*partition_days=*/1, /*retention_days=*/2);
  ASSERT_NE(store, nullptr);
  constexpr int64_t kDayUs = 86'400'000'000;
  const int64_t now_us = absl::ToUnixMicros(absl::Now());
  ASSERT_TRUE(store->Ingest(Batch("y", now_us - 10 * kDayUs, 5, kDayUs)).ok());  // days -10..-6
  ASSERT_TRUE(store->Ingest(Batch("y", now_us - kDayUs, 2, kDayUs / 2)).ok());   // within 2 days
  absl::StatusOr<int64_t> dropped = store->ApplyRetention();
  ASSERT_TRUE(dropped.ok()) << dropped.status();
  EXPECT_EQ(*dropped, 5);
  EXPECT_EQ(CountOf(*store, "y"), 2u);
  // A dropped range can be written again: its partition is made anew.
  ASSERT_TRUE(store->Ingest(Batch("y", now_us - 10 * kDayUs, 1)).ok());
  EXPECT_EQ(CountOf(*store, "y"), 3u);
}

TEST(PgStore, RetentionOnOneReplicaLeavesTheOtherWriting) {
  std::optional<std::string> url = testing::FreshPostgresDatabase();
  if (!url) GTEST_SKIP() << testing::kNoPostgres;
  std::unique_ptr<PgStore> a = MustOpen(*url, "a", /*partition_days=*/1, /*retention_days=*/2);
  std::unique_ptr<PgStore> b = MustOpen(*url, "b", /*partition_days=*/1, /*retention_days=*/2);
  ASSERT_TRUE(a != nullptr && b != nullptr);
  constexpr int64_t kDayUs = 86'400'000'000;
  const int64_t old_us = absl::ToUnixMicros(absl::Now()) - 10 * kDayUs;
  // The second store makes (and remembers) the old partition; the first one's sweep drops it.
  ASSERT_TRUE(b->Ingest(Batch("y", old_us, 3)).ok());
  ASSERT_EQ(a->ApplyRetention().value(), 1);
  // The second store's own sweep forgets what is expired even though it dropped nothing ...
  EXPECT_EQ(b->ApplyRetention().value(), 0);
  absl::StatusOr<IngestResult> again = b->Ingest(Batch("y", old_us, 2));
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->accepted, 2);
  // ... and without a sweep in between, one refused ingest is the most it costs.
  ASSERT_EQ(a->ApplyRetention().value(), 1);
  absl::Status first = b->Ingest(Batch("y", old_us, 1)).status();
  if (!first.ok()) {
    EXPECT_EQ(first.code(), absl::StatusCode::kInternal) << first;
  }
  EXPECT_TRUE(b->Ingest(Batch("y", old_us, 1)).ok());
}

TEST(PgStore, NewerSchemaIsRefusedAndOptionsAreChecked) {
  std::optional<std::string> url = testing::FreshPostgresDatabase();
  if (!url) GTEST_SKIP() << testing::kNoPostgres;
  {
    std::unique_ptr<PgStore> store = MustOpen(*url, "a");
    ASSERT_NE(store, nullptr);
    EXPECT_EQ(store->SchemaVersion().value(), 1);
  }
  std::unique_ptr<PGconn, decltype(&PQfinish)> conn(PQconnectdb(url->c_str()), &PQfinish);
  PQclear(PQexec(conn.get(), "UPDATE fmpc_meta SET value = '99' WHERE key = 'schema_version'"));
  PgStoreOptions options;
  options.url = *url;
  absl::Status newer = PgStore::Open(options).status();
  EXPECT_EQ(newer.code(), absl::StatusCode::kFailedPrecondition) << newer;
  EXPECT_THAT(std::string(newer.message()), HasSubstr("schema version 99 is newer"));
  options.connections = 0;
  EXPECT_THAT(std::string(PgStore::Open(options).status().message()),
              HasSubstr("connections: must be in [1, 64], got 0"));
  options.connections = 4;
  options.url = "postgresql://nobody@127.0.0.1:1/none";
  options.connect_timeout = absl::Seconds(2);
  EXPECT_EQ(PgStore::Open(options).status().code(), absl::StatusCode::kUnavailable);
}

// The same refusal from both stores, so the server maps one error whatever its database.
class RebuildLocks : public ::testing::TestWithParam<std::string> {};

TEST_P(RebuildLocks, SecondHolderIsRefusedUntilTheFirstLetsGo) {
  testing::TempDir dir;
  std::optional<std::string> where = testing::NewStoreLocation(GetParam(), dir, "locks.db");
  if (!where) GTEST_SKIP() << testing::kNoPostgres;
  absl::StatusOr<std::unique_ptr<Store>> store = testing::OpenStore(GetParam(), *where);
  ASSERT_TRUE(store.ok()) << store.status();
  ASSERT_TRUE((*store)->CreateModel("m", "spec", {}).ok());
  absl::StatusOr<std::unique_ptr<RebuildLease>> first = (*store)->TryLockRebuild("m");
  ASSERT_TRUE(first.ok()) << first.status();
  absl::Status second = (*store)->TryLockRebuild("m").status();
  EXPECT_EQ(second.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(second.message()), HasSubstr("a rebuild is already running on replica"));
  first->reset();
  EXPECT_TRUE((*store)->TryLockRebuild("m").ok());
}

INSTANTIATE_TEST_SUITE_P(PgStore, RebuildLocks, ::testing::ValuesIn(testing::kStoreBackends),
                         testing::BackendName);

}  // namespace
}  // namespace fmpc
