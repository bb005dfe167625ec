// Durability on the real file under kill -9: a child process writes through the writer thread
// and reports every acknowledged write to the parent over a pipe; the parent kills it at a
// random moment, five times (each child reopens the file and continues), then checks that every
// acknowledged write is present and that PRAGMA integrity_check is "ok".
//
// The parent never has the database open while a child runs (an SQLite connection must not be
// carried across fork), and children leave by _exit or SIGKILL only.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "gtest/gtest.h"
#include "storage/sqlite_store.h"
#include "testing/temp_dir.h"

namespace fmpc {
namespace {

constexpr int kRounds = 5;

// One child process with a pipe back to the parent.
struct Child {
  pid_t pid = -1;
  int read_fd = -1;
};

// Runs `body(write_fd)` in a child; the child never returns.
template <typename Body>
Child Spawn(Body body) {
  int fds[2];
  EXPECT_EQ(::pipe(fds), 0);
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::close(fds[0]);
    body(fds[1]);
    ::_exit(0);
  }
  ::close(fds[1]);
  return Child{pid, fds[0]};
}

bool ReadInt64(int fd, int64_t* value) {
  char buf[sizeof(int64_t)];
  size_t got = 0;
  while (got < sizeof buf) {
    const ssize_t n = ::read(fd, buf + got, sizeof buf - got);
    if (n <= 0) return false;
    got += static_cast<size_t>(n);
  }
  std::memcpy(value, buf, sizeof buf);
  return true;
}

void WriteInt64(int fd, int64_t value) {
  // 8 bytes < PIPE_BUF: atomic even with several writer threads.
  (void)!::write(fd, &value, sizeof value);
}

// Waits for the child's first acknowledgement, lets it run a random while longer, kills it with
// SIGKILL and returns every value it reported.
std::vector<int64_t> KillAtRandomMoment(Child child, std::mt19937& rng) {
  std::vector<int64_t> reported;
  int64_t v = 0;
  if (ReadInt64(child.read_fd, &v)) reported.push_back(v);
  std::uniform_int_distribution<int> delay_ms(0, 250);
  std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms(rng)));
  ::kill(child.pid, SIGKILL);
  int wstatus = 0;
  ::waitpid(child.pid, &wstatus, 0);
  EXPECT_TRUE(WIFSIGNALED(wstatus) && WTERMSIG(wstatus) == SIGKILL)
      << "the child ended before it was killed (status " << wstatus << ")";
  while (ReadInt64(child.read_fd, &v)) reported.push_back(v);
  ::close(child.read_fd);
  return reported;
}

SqliteStoreOptions Options(const std::string& path) {
  SqliteStoreOptions o;
  o.path = path;
  o.synchronous = SqliteStoreOptions::Synchronous::kFull;
  return o;
}

std::unique_ptr<SqliteStore> OpenOrDie(const std::string& path) {
  absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(Options(path));
  if (!store.ok()) ::_exit(2);
  return *std::move(store);
}

// ---------------------------------------------------------------------------------------------
// Samples

constexpr int kWriterThreads = 3;
constexpr int kSamplesPerBatch = 500;

double ValueOf(int64_t batch_id, int i) { return static_cast<double>(batch_id) * 0.5 + i; }

// Child: kWriterThreads threads ingest distinct batches forever, reporting each acknowledged one.
void IngestForever(const std::string& path, int round, int fd) {
  std::unique_ptr<SqliteStore> store = OpenOrDie(path);
  std::vector<std::thread> threads;
  for (int t = 0; t < kWriterThreads; ++t) {
    threads.emplace_back([&store, round, t, fd] {
      for (int64_t k = 0;; ++k) {
        const int64_t batch_id = (static_cast<int64_t>(round) * 10 + t) * 1'000'000 + k;
        std::vector<SampleBatch> batches(1);
        for (int i = 0; i < kSamplesPerBatch; ++i) {
          batches[0].samples.push_back(
              HistorianSample{"dur" + std::to_string(t), batch_id * kSamplesPerBatch + i,
                              ValueOf(batch_id, i), i % 7 == 0 ? Quality::kBad : Quality::kGood});
        }
        absl::StatusOr<IngestResult> r = store->Ingest(std::move(batches));
        if (!r.ok() || r->accepted != kSamplesPerBatch) ::_exit(3);
        WriteInt64(fd, batch_id);  // Only after Ingest returned: the batch is committed.
      }
    });
  }
  for (auto& th : threads) th.join();
}

TEST(StorageDurability, AcknowledgedBatchesSurviveKill) {
  testing::TempDir dir;
  const std::string path = dir.File("durable.db");
  std::mt19937 rng(20261214);
  std::set<int64_t> acknowledged;
  for (int round = 0; round < kRounds; ++round) {
    Child child = Spawn([&](int fd) { IngestForever(path, round, fd); });
    std::vector<int64_t> acks = KillAtRandomMoment(child, rng);
    EXPECT_FALSE(acks.empty()) << "round " << round << " acknowledged nothing";
    acknowledged.insert(acks.begin(), acks.end());
  }
  std::unique_ptr<SqliteStore> store = OpenOrDie(path);
  absl::StatusOr<std::string> integrity = store->IntegrityCheck();
  ASSERT_TRUE(integrity.ok()) << integrity.status();
  EXPECT_EQ(*integrity, "ok");
  int64_t missing = 0;
  for (int64_t batch_id : acknowledged) {
    const int t = static_cast<int>((batch_id / 1'000'000) % 10);
    SampleQuery q;
    q.tags = {"dur" + std::to_string(t)};
    q.from_us = batch_id * kSamplesPerBatch;
    q.to_us = q.from_us + kSamplesPerBatch;
    absl::StatusOr<std::vector<TagSeries>> series = store->Query(q);
    ASSERT_TRUE(series.ok()) << series.status();
    const std::vector<StoredPoint>& points = (*series)[0].points;
    bool intact = points.size() == static_cast<size_t>(kSamplesPerBatch);
    for (size_t i = 0; intact && i < points.size(); ++i) {
      intact = points[i].value == ValueOf(batch_id, static_cast<int>(i)) &&
               points[i].quality == (i % 7 == 0 ? Quality::kBad : Quality::kGood);
    }
    if (!intact) ++missing;
  }
  EXPECT_EQ(missing, 0) << "of " << acknowledged.size() << " acknowledged batches";
  EXPECT_GT(acknowledged.size(), static_cast<size_t>(kRounds));
}

// ---------------------------------------------------------------------------------------------
// Rule sets

constexpr size_t kBlobBytes = 3 << 20;  // Large enough that a kill often lands mid-write.

// Deterministic content for version v, with v in the first 8 bytes.
std::string Pattern(int64_t v, size_t bytes) {
  std::string out(bytes, '\0');
  uint64_t x = static_cast<uint64_t>(v) * 0x9E3779B97F4A7C15ull + 1;
  for (size_t i = 0; i < bytes; ++i) {
    x = x * 6364136223846793005ull + 1442695040888963407ull;
    out[i] = static_cast<char>(x >> 56);
  }
  std::memcpy(out.data(), &v, sizeof v);
  return out;
}

NewRuleSet SetFor(int64_t v) {
  NewRuleSet set;
  set.stats.raw_rule_count = v;
  set.r_blob = Pattern(v, kBlobBytes);
  set.s_blob = Pattern(-v, kBlobBytes / 3);
  return set;
}

// Child: adds and activates new versions forever, reporting each acknowledged version.
void RebuildForever(const std::string& path, int fd) {
  std::unique_ptr<SqliteStore> store = OpenOrDie(path);
  absl::StatusOr<std::vector<RuleSetInfo>> list = store->ListRuleSets("m");
  if (!list.ok() || list->empty()) ::_exit(4);
  for (int64_t next = list->front().version + 1;; ++next) {
    absl::StatusOr<RuleSetInfo> info = store->AddRuleSet("m", SetFor(next), /*activate=*/true);
    if (!info.ok() || info->version != next) ::_exit(5);
    WriteInt64(fd, next);
  }
}

TEST(StorageDurability, RuleSetActivationIsAtomicUnderKill) {
  testing::TempDir dir;
  const std::string path = dir.File("rules.db");
  {
    std::unique_ptr<SqliteStore> store = OpenOrDie(path);
    ASSERT_TRUE(store->CreateModel("m", "spec", {}).ok());
    ASSERT_TRUE(store->AddRuleSet("m", SetFor(1), true).ok());
  }
  std::mt19937 rng(7);
  int64_t last_acknowledged = 1;
  for (int round = 0; round < kRounds; ++round) {
    Child child = Spawn([&](int fd) { RebuildForever(path, fd); });
    std::vector<int64_t> acks = KillAtRandomMoment(child, rng);
    ASSERT_FALSE(acks.empty()) << "round " << round;
    last_acknowledged = acks.back();

    // After each kill: the active set is the last acknowledged version, or the one that was in
    // flight if its COMMIT had completed; never anything else, and always whole.
    std::unique_ptr<SqliteStore> store = OpenOrDie(path);
    absl::StatusOr<RuleSet> active = store->GetRuleSet("m", 0);
    ASSERT_TRUE(active.ok()) << active.status();
    const int64_t v = active->info.version;
    EXPECT_TRUE(v == last_acknowledged || v == last_acknowledged + 1)
        << "active " << v << ", last acknowledged " << last_acknowledged;
    EXPECT_EQ(active->info.stats.raw_rule_count, v);
    EXPECT_TRUE(active->r_blob == Pattern(v, kBlobBytes)) << "r_blob of version " << v;
    EXPECT_TRUE(active->s_blob == Pattern(-v, kBlobBytes / 3)) << "s_blob of version " << v;
    absl::StatusOr<std::vector<RuleSetInfo>> list = store->ListRuleSets("m");
    ASSERT_TRUE(list.ok());
    EXPECT_EQ(list->front().version, v) << "a version newer than the active one was stored";
    absl::StatusOr<std::string> integrity = store->IntegrityCheck();
    ASSERT_TRUE(integrity.ok());
    EXPECT_EQ(*integrity, "ok");
    last_acknowledged = v;
  }
  // The surviving history still rolls back to the version activated before.
  std::unique_ptr<SqliteStore> store = OpenOrDie(path);
  absl::StatusOr<Activation> back = store->RollbackRuleSet("m");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->active_version, last_acknowledged - 1);
  absl::StatusOr<RuleSet> previous = store->GetRuleSet("m", 0);
  ASSERT_TRUE(previous.ok());
  EXPECT_TRUE(previous->r_blob == Pattern(last_acknowledged - 1, kBlobBytes));
}

}  // namespace
}  // namespace fmpc
