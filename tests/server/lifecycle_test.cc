// fmpc-server as a separate process: it drains on SIGTERM and exits 0 promptly, every sample it
// acknowledged is in the SQLite file after a SIGTERM or a kill -9 at any moment, and a database
// it cannot own (read-only, locked by another process) stops it at start with a clear error.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "storage/internal/sqlite.h"
#include "storage/sqlite_store.h"
#include "tests/server/child_server.h"
#include "tests/server/fault_support.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::fmpc::testing::AckingIngestClient;
using ::fmpc::testing::ChildServer;
using ::fmpc::testing::ConnectTo;
using ::fmpc::testing::DescribeWaitStatus;
using ::fmpc::testing::TempDir;
using ::testing::HasSubstr;

TEST(Lifecycle, SigtermDrainsExitsZeroAndKeepsAcknowledgedSamples) {
  TempDir dir;
  const std::string db = dir.path() + "/fmpc.db";
  ChildServer child({"--db", db}, dir.path() + "/server.log");
  ASSERT_TRUE(child.Start()) << child.log();

  std::unique_ptr<Connection> c = ConnectTo(child);
  ASSERT_NE(c, nullptr);
  EXPECT_TRUE(testing::IsServing(*c));

  absl::StatusOr<fmpc::v1::IngestResponse> r =
      testing::IngestBatches(*c, testing::FirstOrderPlantData(500));
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->accepted(), 1000);

  ASSERT_TRUE(child.Signal(SIGTERM));
  const int status = child.Wait(std::chrono::seconds(30));
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status) << "\n" << child.log();
  EXPECT_EQ(WEXITSTATUS(status), 0) << child.log();
  EXPECT_THAT(child.log(), HasSubstr("event=stopped"));

  SqliteStoreOptions store_options;
  store_options.path = db;
  store_options.create_if_missing = false;
  absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(store_options);
  ASSERT_TRUE(store.ok()) << store.status();
  SampleQuery query;
  query.tags = {"y", "u"};
  absl::StatusOr<std::vector<TagSeries>> series = (*store)->Query(query);
  ASSERT_TRUE(series.ok()) << series.status();
  EXPECT_EQ((*series)[0].points.size(), 500u);
  EXPECT_EQ((*series)[1].points.size(), 500u);
  EXPECT_EQ((*store)->IntegrityCheck().value_or(""), "ok");
}

// With a client channel open (idle, as every DCS gateway keeps one), SIGTERM must not wait on the
// idle connection. The default drain grace is 30 s: exiting within a few seconds shows the
// server does not wait on idle connections.
TEST(Lifecycle, SigtermWithAnIdleOpenChannelExitsZeroPromptly) {
  TempDir dir;
  ChildServer child({"--db", dir.path() + "/fmpc.db"}, dir.path() + "/server.log");
  ASSERT_TRUE(child.Start()) << child.log();
  std::unique_ptr<Connection> c = ConnectTo(child);
  ASSERT_NE(c, nullptr);
  ASSERT_TRUE(testing::IngestBatches(*c, testing::FirstOrderPlantData(10)).ok());
  ASSERT_TRUE(testing::StatusOf(*c, c->health(), &grpc::health::v1::Health::Stub::Check,
                                grpc::health::v1::HealthCheckRequest())
                  .ok());

  const auto start = std::chrono::steady_clock::now();
  ASSERT_TRUE(child.Signal(SIGTERM));
  const int status = child.Wait(std::chrono::seconds(3));
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status) << " after " << seconds << " s\n"
                                 << child.log();
  EXPECT_EQ(WEXITSTATUS(status), 0) << child.log();
  RecordProperty("exit_seconds", std::to_string(seconds));
}

// SIGTERM while a client ingests back to back: in-flight calls finish (or are refused), the
// writer is flushed, exit 0 — and every acknowledged call is in the file.
TEST(Lifecycle, SigtermDuringIngestKeepsEveryAcknowledgedCallAndExitsZero) {
  TempDir dir;
  const std::string db = dir.path() + "/fmpc.db";
  ChildServer child({"--db", db}, dir.path() + "/server.log");
  ASSERT_TRUE(child.Start()) << child.log();
  AckingIngestClient client(child.address(), "", 0);
  while (client.acked_count() < 3) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_TRUE(child.Signal(SIGTERM));
  const int status = child.Wait(std::chrono::seconds(10));
  client.Stop();
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status) << "\n" << child.log();
  EXPECT_EQ(WEXITSTATUS(status), 0) << child.log();
  EXPECT_THAT(client.unexpected(), ::testing::IsEmpty());
  EXPECT_EQ(testing::VerifyFaultSamples(db, client.acked(), client.next_call()), "");
}

// A stream the client never closes holds the drain only until --drain-seconds; then it is
// cancelled and the server still exits 0.
TEST(Lifecycle, SigtermCancelsAStreamThatOutlivesTheDrainGrace) {
  TempDir dir;
  ChildServer child({"--db", dir.path() + "/fmpc.db", "--drain-seconds", "1"},
                    dir.path() + "/server.log");
  ASSERT_TRUE(child.Start()) << child.log();
  std::unique_ptr<Connection> c = ConnectTo(child);
  ASSERT_NE(c, nullptr);
  auto context = c->NewContext(std::chrono::milliseconds(20000));
  fmpc::v1::IngestResponse response;
  auto writer = c->historian().Ingest(context.get(), &response);
  ASSERT_TRUE(writer->Write(testing::FaultBatch(0, 0)));
  // Write() returning true only means the batch left the client: wait until the server has
  // committed it, so the stream is surely in flight there when SIGTERM arrives (without this,
  // about 1 run in 15 signalled a server that had no call yet and exited at once).
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  bool committed = false;
  while (!committed && std::chrono::steady_clock::now() < give_up) {
    auto query_context = c->NewContext(std::chrono::milliseconds(2000));
    fmpc::v1::QueryRequest query;
    query.add_tags(testing::kFaultTagA);
    fmpc::v1::QueryResponse answer;
    committed = c->historian().Query(query_context.get(), query, &answer).ok() &&
                answer.series_size() == 1 && answer.series(0).points_size() > 0;
    if (!committed) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_TRUE(committed) << "the first batch never became visible:\n" << child.log();

  const auto start = std::chrono::steady_clock::now();
  ASSERT_TRUE(child.Signal(SIGTERM));
  const int status = child.Wait(std::chrono::seconds(6));
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status) << "\n" << child.log();
  EXPECT_EQ(WEXITSTATUS(status), 0) << child.log();
  EXPECT_GE(seconds, 0.9) << "the open stream was not given its grace period";
  writer->WritesDone();
  const grpc::Status finish = writer->Finish();
  EXPECT_FALSE(finish.ok()) << "a stream cut by shutdown must not look acknowledged";
}

// SIGTERM with a stream in flight: while it drains, health answers NOT_SERVING (once it went
// straight from SERVING to unreachable) and every new call is refused UNAVAILABLE, never
// CANCELLED; the stream itself completes and is acknowledged; then exit 0. (A call that races
// the listener's final stop, after the drain, can still be reset by gRPC itself: the second
// client stops calling before the stream closes.)
TEST(Lifecycle, DrainReportsNotServing) {
  TempDir dir;
  ChildServer child({"--db", dir.path() + "/fmpc.db", "--drain-seconds", "20"},
                    dir.path() + "/server.log");
  ASSERT_TRUE(child.Start()) << child.log();
  std::unique_ptr<Connection> c = ConnectTo(child);
  ASSERT_NE(c, nullptr);
  auto context = c->NewContext(std::chrono::milliseconds(30000));
  fmpc::v1::IngestResponse response;
  auto writer = c->historian().Ingest(context.get(), &response);
  ASSERT_TRUE(writer->Write(testing::FaultBatch(0, 0)));
  // Wait until the server has committed the first batch: the stream is surely in flight there.
  auto query = [&c](std::chrono::milliseconds deadline) {
    auto query_context = c->NewContext(deadline);
    fmpc::v1::QueryRequest request;
    request.add_tags(testing::kFaultTagA);
    fmpc::v1::QueryResponse answer;
    grpc::Status status = c->historian().Query(query_context.get(), request, &answer);
    if (status.ok() && (answer.series_size() != 1 || answer.series(0).points_size() == 0)) {
      status = grpc::Status(grpc::StatusCode::NOT_FOUND, "not yet committed");
    }
    return status;
  };
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (!query(std::chrono::milliseconds(2000)).ok() &&
         std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_TRUE(query(std::chrono::milliseconds(2000)).ok()) << child.log();

  // A second client calls back to back through the drain.
  std::atomic<bool> stop{false};
  std::vector<grpc::StatusCode> codes;
  std::thread caller([&] {
    while (!stop.load()) codes.push_back(query(std::chrono::milliseconds(2000)).error_code());
  });
  EXPECT_TRUE(child.Signal(SIGTERM));  // EXPECT: `caller` must be joined below
  grpc::health::v1::HealthCheckResponse::ServingStatus seen =
      grpc::health::v1::HealthCheckResponse::SERVING;
  grpc::Status health_status;
  const auto health_give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (seen == grpc::health::v1::HealthCheckResponse::SERVING &&
         std::chrono::steady_clock::now() < health_give_up) {
    grpc::health::v1::HealthCheckResponse health;
    auto health_context = c->NewContext(std::chrono::milliseconds(2000));
    health_status = c->health().Check(health_context.get(), {}, &health);
    if (!health_status.ok()) break;
    seen = health.status();
  }
  EXPECT_TRUE(health_status.ok()) << health_status.error_message() << "\n" << child.log();
  EXPECT_EQ(seen, grpc::health::v1::HealthCheckResponse::NOT_SERVING);
  // Still draining: new calls are refused UNAVAILABLE.
  const grpc::Status during = query(std::chrono::milliseconds(2000));
  EXPECT_EQ(during.error_code(), grpc::StatusCode::UNAVAILABLE) << during.error_message();

  // Long enough for the second client to call many times during the drain.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  stop.store(true);
  caller.join();

  // The stream in flight completes and is acknowledged, then the server exits.
  ASSERT_TRUE(writer->Write(testing::FaultBatch(0, 1)));
  writer->WritesDone();
  const grpc::Status finish = writer->Finish();
  EXPECT_TRUE(finish.ok()) << finish.error_message() << "\n" << child.log();
  EXPECT_GT(response.accepted(), 0);
  const int status = child.Wait(std::chrono::seconds(10));
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status) << "\n" << child.log();
  EXPECT_EQ(WEXITSTATUS(status), 0) << child.log();
  int unavailable = 0;
  for (grpc::StatusCode code : codes) {
    EXPECT_NE(code, grpc::StatusCode::CANCELLED);
    if (code == grpc::StatusCode::UNAVAILABLE) ++unavailable;
  }
  EXPECT_GT(unavailable, 0);
}

// kill -9 at a random moment while Ingest calls are in flight, five times on the same file, the
// server restarted each time: every sample of every acknowledged call is present with its value,
// no batch is half stored, integrity_check is ok, and ingest continues after the restart.
TEST(Ingest, AcknowledgedSamplesSurviveKill) {
  TempDir dir;
  const std::string db = dir.path() + "/fmpc.db";
  std::mt19937 random(20261214);
  std::vector<int64_t> acked;
  int64_t next_call = 0;
  for (int round = 0; round < 5; ++round) {
    ChildServer child({"--db", db}, dir.path() + "/server.log");
    ASSERT_TRUE(child.Start()) << "round " << round << ":\n" << child.log();
    AckingIngestClient client(child.address(), "", next_call);
    // At least one acknowledgement in this round, then a random moment mid-stream.
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (client.acked_count() < 1 && std::chrono::steady_clock::now() < give_up) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    // last_error() is only safe to read once the client's loop has stopped.
    ASSERT_GE(client.acked_count(), 1)
        << "round " << round << ": " << (client.stopped_early() ? client.last_error() : "");
    std::this_thread::sleep_for(
        std::chrono::microseconds(std::uniform_int_distribution<int>(0, 300000)(random)));
    ASSERT_TRUE(child.Signal(SIGKILL));
    const int status = child.Wait(std::chrono::seconds(10));
    ASSERT_TRUE(WIFSIGNALED(status)) << DescribeWaitStatus(status);
    client.Stop();
    EXPECT_THAT(client.unexpected(), ::testing::IsEmpty());
    acked.insert(acked.end(), client.acked().begin(), client.acked().end());
    next_call = client.next_call();
    int64_t stored = 0;
    ASSERT_EQ(testing::VerifyFaultSamples(db, acked, next_call, &stored), "") << "round " << round;
    EXPECT_GE(stored, static_cast<int64_t>(acked.size()) * 2 * testing::kBatchesPerCall *
                          testing::kSamplesPerBatch);
  }
  EXPECT_GE(acked.size(), 5u);
}

TEST(Lifecycle, RefusesANonLoopbackListenerWithoutTls) {
  TempDir dir;
  ChildServer child({"--db", dir.path() + "/x.db", "--listen", "0.0.0.0:0"},
                    dir.path() + "/server.log");
  EXPECT_FALSE(child.Start());
  const int status = child.exit_status();
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status);
  EXPECT_EQ(WEXITSTATUS(status), 2);
  EXPECT_THAT(child.log(), HasSubstr("--insecure"));
}

// Another process owns the file (the store's "<db>.lock" flock): exit 1 at start, saying so.
TEST(Lifecycle, DatabaseLockedByAnotherProcessIsAClearErrorAtStart) {
  TempDir dir;
  const std::string db = dir.path() + "/fmpc.db";
  SqliteStoreOptions options;
  options.path = db;
  absl::StatusOr<std::unique_ptr<SqliteStore>> owner = SqliteStore::Open(options);
  ASSERT_TRUE(owner.ok()) << owner.status();
  ChildServer child({"--db", db}, dir.path() + "/server.log");
  EXPECT_FALSE(child.Start());
  const int status = child.exit_status();
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status) << "\n" << child.log();
  EXPECT_EQ(WEXITSTATUS(status), 1);
  EXPECT_THAT(child.log(), HasSubstr("event=start_failed"));
  EXPECT_THAT(child.log(), HasSubstr("already open for writing"));
  EXPECT_THAT(child.log(), HasSubstr(db));
  owner->reset();
  EXPECT_TRUE(child.Start()) << "the file is usable once the other owner is gone:\n" << child.log();
}

// A process holding an SQLite lock on the file without the flock (e.g. the sqlite3 shell in
// exclusive mode): exit 1 once storage.busy_timeout_ms has passed, naming the cause.
TEST(Lifecycle, DatabaseHeldBySqliteLockIsAClearErrorAtStart) {
  TempDir dir;
  const std::string db = dir.path() + "/fmpc.db";
  {
    SqliteStoreOptions options;
    options.path = db;
    ASSERT_TRUE(SqliteStore::Open(options).ok());
  }
  const std::string config = dir.path() + "/fmpc.toml";
  {
    std::FILE* f = std::fopen(config.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fprintf(f, "db = \"%s\"\nlisten = \"127.0.0.1:0\"\n[storage]\nbusy_timeout_ms = 200\n",
                 db.c_str());
    std::fclose(f);
  }
  absl::StatusOr<internal::SqliteDb> holder =
      internal::SqliteDb::Open(db, SQLITE_OPEN_READWRITE, 100);
  ASSERT_TRUE(holder.ok()) << holder.status();
  ASSERT_TRUE(holder->Exec("PRAGMA locking_mode = EXCLUSIVE; BEGIN EXCLUSIVE;", "lock").ok());
  ChildServer child({"--config", config}, dir.path() + "/server.log");
  EXPECT_FALSE(child.Start());
  const int status = child.exit_status();
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status) << "\n" << child.log();
  EXPECT_EQ(WEXITSTATUS(status), 1);
  EXPECT_THAT(child.log(), HasSubstr("locked by another connection or process"));
  EXPECT_THAT(child.log(), HasSubstr("200 ms"));
}

// A read-only database file: exit 1 at start with PERMISSION_DENIED naming the file. The
// server runs as "nobody" (root ignores file modes).
TEST(Lifecycle, ReadOnlyDatabaseIsAClearErrorAtStart) {
  TempDir dir;
  const std::string db = dir.path() + "/fmpc.db";
  {
    SqliteStoreOptions options;
    options.path = db;
    ASSERT_TRUE(SqliteStore::Open(options).ok());
  }
  ASSERT_EQ(chmod(dir.path().c_str(), 0777), 0);  // the directory stays writable
  ASSERT_EQ(chmod(db.c_str(), 0444), 0);
  ASSERT_EQ(chmod((db + ".lock").c_str(), 0444), 0);
  ChildServer child({"--db", db}, dir.path() + "/server.log");
  child.set_run_as_nobody(geteuid() == 0);
  EXPECT_FALSE(child.Start());
  const int status = child.exit_status();
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status) << "\n" << child.log();
  EXPECT_EQ(WEXITSTATUS(status), 1) << child.log();
  EXPECT_THAT(child.log(), HasSubstr("PERMISSION_DENIED"));
  EXPECT_THAT(child.log(), HasSubstr("read-only"));
  EXPECT_THAT(child.log(), HasSubstr(db));
}

}  // namespace
}  // namespace fmpc
