// kill -9 of fmpc-server at random points of ingest, rule-set rebuild, activation and WAL
// checkpoint; the disk filling up; I/O errors and a full disk injected under SQLite, and power
// loss (fault_vfs.h: the same server over a VFS shim). Each kill scenario runs FMPC_FAULT_TRIALS
// trials (default 5; the long run is deploy/faults.sh, 20) on one database file, the server
// restarted after each kill.
// After every kill: PRAGMA integrity_check is ok, every acknowledged sample is present, and the
// active rule set is a complete version that serves Predict (no half rule set).
//
// Randomness: FMPC_FAULT_SEED (default: the clock) seeds the kill moments; the seed is printed
// so a failure can be replayed. Each scenario prints one "FAULTS ..." line for the script.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "storage/sqlite_store.h"
#include "tests/server/child_server.h"
#include "tests/server/fault_support.h"
#include "tests/server/fault_vfs.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::fmpc::testing::AckingIngestClient;
using ::fmpc::testing::ChildServer;
using ::fmpc::testing::DescribeWaitStatus;
using ::testing::HasSubstr;

int Trials() {
  const char* text = std::getenv("FMPC_FAULT_TRIALS");
  const int n = text != nullptr ? std::atoi(text) : 0;
  return n > 0 ? n : 5;
}

unsigned Seed() {
  const char* text = std::getenv("FMPC_FAULT_SEED");
  if (text != nullptr && *text != '\0')
    return static_cast<unsigned>(std::strtoul(text, nullptr, 10));
  return static_cast<unsigned>(std::chrono::steady_clock::now().time_since_epoch().count());
}

class Faults : public ::testing::Test {
 protected:
  void SetUp() override {
    seed_ = Seed();
    random_.seed(seed_);
    std::printf("FMPC_FAULT_SEED=%u FMPC_FAULT_TRIALS=%d\n", seed_, Trials());
    db_ = dir_.path() + "/fmpc.db";
    control_ = dir_.path() + "/fault.control";
  }

  // fmpc-server over the storage-fault shim, driven by control_; with a nonzero
  // `power_loss_seed` a kill -9 also loses every write not yet synced.
  std::unique_ptr<ChildServer> ShimServer(std::vector<std::string> args,
                                          unsigned power_loss_seed = 0) {
    auto server = std::make_unique<ChildServer>(std::move(args), log_path());
    server->set_binary(testing::FaultVfsServerBinary());
    server->set_environment(testing::kFaultVfsControlEnv, control_);
    if (power_loss_seed != 0) {
      server->set_environment(testing::kFaultVfsPowerLossEnv, std::to_string(power_loss_seed));
    }
    return server;
  }

  // A config file with the database and checkpoints every `checkpoint_pages` WAL pages.
  std::string CheckpointConfig(int checkpoint_pages, const char* synchronous = "full") {
    const std::string config = dir_.path() + "/fmpc.toml";
    std::FILE* f = std::fopen(config.c_str(), "w");
    EXPECT_NE(f, nullptr);
    if (f == nullptr) return config;
    std::fprintf(f,
                 "db = \"%s\"\nlisten = \"127.0.0.1:0\"\n[storage]\n"
                 "wal_autocheckpoint_pages = %d\nsynchronous = \"%s\"\n",
                 db_.c_str(), checkpoint_pages, synchronous);
    std::fclose(f);
    return config;
  }

  // One Ingest call of the fault data set (fault_support.h), call index `k`.
  static grpc::Status IngestCall(const Connection& c, int64_t k) {
    auto context = c.NewContext();
    fmpc::v1::IngestResponse response;
    auto writer = c.historian().Ingest(context.get(), &response);
    for (int j = 0; j < testing::kBatchesPerCall; ++j) writer->Write(testing::FaultBatch(k, j));
    writer->WritesDone();
    return writer->Finish();
  }

  // A rebuild-and-activate of "plant" on its own thread; `acked_version` is set to the version
  // the client saw activated, if the call finished OK.
  static std::thread StartRebuild(const Connection& c, std::atomic<int64_t>* acked_version) {
    return std::thread([&c, acked_version] {
      fmpc::v1::RebuildRuleSetRequest request;
      request.set_model("plant");
      auto context = c.NewContext();
      auto reader = c.models().RebuildRuleSet(context.get(), request);
      fmpc::v1::RebuildEvent event;
      int64_t done_version = 0;
      while (reader->Read(&event)) {
        if (event.has_done() && event.done().activated()) {
          done_version = event.done().rule_set_version();
        }
      }
      if (reader->Finish().ok()) acked_version->store(done_version);
    });
  }

  std::string log_path() const { return dir_.path() + "/server.log"; }
  int Uniform(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(random_); }
  void SleepMicros(int us) { std::this_thread::sleep_for(std::chrono::microseconds(us)); }

  static std::unique_ptr<Connection> ConnectTo(const ChildServer& server) {
    return testing::ConnectTo(server, std::chrono::milliseconds(20000));
  }

  // SIGKILL and reap; the store must then open cleanly with integrity "ok".
  std::string KillAndCheckIntegrity(ChildServer& server) {
    if (!server.Signal(SIGKILL)) return "could not signal the server";
    const int status = server.Wait(std::chrono::seconds(10));
    if (!(WIFSIGNALED(status) || WIFEXITED(status))) {
      return "server did not end: " + DescribeWaitStatus(status);
    }
    return testing::VerifyFaultSamples(db_, {}, 0);
  }

  // After a kill under the ingest load of `client`: stops it and checks that every call
  // acknowledged in this and the earlier trials (`acked`, which gains the client's) is in the
  // store; `next_call` moves past the client's calls.
  void StopAndVerifyAcknowledged(AckingIngestClient& client, std::vector<int64_t>& acked,
                                 int64_t& next_call, int trial) {
    client.Stop();
    ASSERT_THAT(client.unexpected(), ::testing::IsEmpty());
    acked.insert(acked.end(), client.acked().begin(), client.acked().end());
    next_call = client.next_call();
    ASSERT_EQ(testing::VerifyFaultSamples(db_, acked, next_call), "") << "trial " << trial;
  }

  // A model "plant" with active version 1 (and, when `versions` is 2, an inactive version 2).
  void MakeModel(int versions) {
    ChildServer server({"--db", db_}, log_path());
    ASSERT_TRUE(server.Start()) << server.log();
    std::unique_ptr<Connection> c = ConnectTo(server);
    ASSERT_TRUE(testing::IngestBatches(*c, testing::FirstOrderPlantData(20000)).ok());
    ASSERT_TRUE(testing::CreateModel(*c, testing::FirstOrderModel("plant")).ok());
    const auto start = std::chrono::steady_clock::now();
    absl::StatusOr<fmpc::v1::BuildStatistics> built = testing::Rebuild(*c, "plant");
    rebuild_us_ = static_cast<int>(std::chrono::duration_cast<std::chrono::microseconds>(
                                       std::chrono::steady_clock::now() - start)
                                       .count());
    ASSERT_TRUE(built.ok()) << built.status();
    if (versions == 2) {
      fmpc::v1::RebuildRuleSetRequest request;
      request.set_model("plant");
      request.set_skip_activation(true);
      auto context = c->NewContext();
      auto reader = c->models().RebuildRuleSet(context.get(), request);
      fmpc::v1::RebuildEvent event;
      while (reader->Read(&event)) {
      }
      ASSERT_TRUE(reader->Finish().ok());
    }
    server.Signal(SIGTERM);
    ASSERT_TRUE(WIFEXITED(server.Wait(std::chrono::seconds(30))));
  }

  std::string ListRuleSets(const Connection& c, fmpc::v1::ListRuleSetsResponse* out) {
    fmpc::v1::ListRuleSetsRequest list;
    list.set_model("plant");
    const grpc::Status s =
        CallUnary(c, c.models(), &fmpc::v1::Models::Stub::ListRuleSets, list, out);
    return s.ok() ? "" : "ListRuleSets: " + s.error_message();
  }

  // After a restart: the model's active version is `expected` (any of them), it serves Predict,
  // and every listed version is complete.
  std::string CheckActiveServes(const ChildServer& server, const std::vector<int64_t>& expected,
                                int64_t* active_out = nullptr) {
    std::unique_ptr<Connection> c = ConnectTo(server);
    if (c == nullptr) return "no connection";
    fmpc::v1::ListRuleSetsResponse sets;
    if (std::string listed = ListRuleSets(*c, &sets); !listed.empty()) return listed;
    const int64_t active = sets.active_version();
    if (active_out != nullptr) *active_out = active;
    if (std::find(expected.begin(), expected.end(), active) == expected.end()) {
      return "active version " + std::to_string(active) + " is not one of the expected";
    }
    for (const fmpc::v1::RuleSetInfo& info : sets.rule_sets()) {
      if (info.statistics().raw_rule_count() <= 0) {
        return "version " + std::to_string(info.version()) + " has no rules";
      }
    }
    fmpc::v1::PredictRequest predict = testing::PredictRequestOf("plant", 5, "u", 0.5);
    fmpc::v1::PredictResponse response;
    const grpc::Status s =
        CallUnary(*c, c->control(), &fmpc::v1::Control::Stub::Predict, predict, &response);
    if (!s.ok()) return "Predict after restart: " + s.error_message();
    if (response.rule_set_version() != active) {
      return "Predict used version " + std::to_string(response.rule_set_version()) +
             ", active is " + std::to_string(active);
    }
    if (response.predicted_outputs_size() != 1 ||
        response.predicted_outputs(0).values_size() != 5) {
      return "Predict answered an incomplete prediction";
    }
    return "";
  }

  // What one trial of RunActivationTrials reports: KillAndCheckIntegrity's verdict and the
  // versions that may be active after the restart.
  struct TrialOutcome {
    std::string integrity;
    std::vector<int64_t> allowed;
  };
  // Runs the operation under test on the serving `server` (whose rule sets were `before`) and
  // kills it at the trial's moment.
  using ActivationTrial =
      std::function<TrialOutcome(int trial, ChildServer& server, const Connection& c,
                                 const fmpc::v1::ListRuleSetsResponse& before)>;

  // Trials() kills of fmpc-server on the model of MakeModel, one `trial` each; after every kill
  // the store is intact and the restarted server serves one of the allowed versions.
  void RunActivationTrials(const ActivationTrial& trial) {
    const int trials = Trials();
    for (int t = 0; t < trials; ++t) {
      ChildServer server({"--db", db_}, log_path());
      ASSERT_TRUE(server.Start()) << server.log();
      std::unique_ptr<Connection> c = ConnectTo(server);
      ASSERT_NE(c, nullptr);
      fmpc::v1::ListRuleSetsResponse before;
      ASSERT_EQ(ListRuleSets(*c, &before), "");
      const TrialOutcome outcome = trial(t, server, *c, before);
      ASSERT_EQ(outcome.integrity, "") << "trial " << t;
      ASSERT_TRUE(server.Start()) << server.log();
      ASSERT_EQ(CheckActiveServes(server, outcome.allowed), "") << "trial " << t;
      server.Signal(SIGKILL);
      server.Wait(std::chrono::seconds(10));
    }
  }

  testing::TempDir dir_;
  std::string db_;
  std::string control_;
  unsigned seed_ = 0;
  std::mt19937 random_;
  int rebuild_us_ = 0;
};

// Kill at a random moment (0–200 ms after the first acknowledgement of the round) while a client
// ingests back to back.
TEST_F(Faults, KillDuringIngest) {
  std::vector<int64_t> acked;
  int64_t next_call = 0;
  const int trials = Trials();
  for (int trial = 0; trial < trials; ++trial) {
    ChildServer server({"--db", db_}, log_path());
    ASSERT_TRUE(server.Start()) << "trial " << trial << ":\n" << server.log();
    AckingIngestClient client(server.address(), "", next_call);
    while (client.acked_count() < 1 && !client.stopped_early()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    SleepMicros(Uniform(0, 200000));
    server.Signal(SIGKILL);
    server.Wait(std::chrono::seconds(10));
    ASSERT_NO_FATAL_FAILURE(StopAndVerifyAcknowledged(client, acked, next_call, trial));
  }
  std::printf("FAULTS scenario=ingest trials=%d acknowledged_calls=%zu held=%d\n", trials,
              acked.size(), trials);
}

// Kill at a random moment of a RebuildRuleSet (0–3× a rebuild's duration after it started; every
// fourth trial right after the client saw it finish):
// after restart the active version is the previous one, or the new one if its (atomic)
// store-and-activate committed — and exactly the new one when the client saw it done.
using Rebuild = Faults;
TEST_F(Rebuild, AtomicActivation) {
  ASSERT_NO_FATAL_FAILURE(MakeModel(1));
  int completed = 0;
  RunActivationTrials([&](int trial, ChildServer& server, const Connection& c,
                          const fmpc::v1::ListRuleSetsResponse& before) {
    int64_t newest = 0;
    for (const auto& info : before.rule_sets()) newest = std::max(newest, info.version());
    std::atomic<int64_t> acked_version{0};
    std::thread rebuild = StartRebuild(c, &acked_version);
    // Every fourth trial kills right after the client saw the build finish (the acknowledged
    // branch); the others at a random moment of the build.
    const bool after_ack = trial % 4 == 3;
    if (after_ack) {
      rebuild.join();
    } else {
      SleepMicros(Uniform(0, std::max(20000, rebuild_us_ * 3)));
    }
    TrialOutcome outcome{KillAndCheckIntegrity(server), {before.active_version(), newest + 1}};
    if (!after_ack) rebuild.join();
    if (acked_version.load() != 0) {
      outcome.allowed = {acked_version.load()};
      ++completed;
    }
    return outcome;
  });
  const int trials = Trials();
  std::printf(
      "FAULTS scenario=rebuild trials=%d completed_before_kill=%d first_rebuild_ms=%d held=%d\n",
      trials, completed, rebuild_us_ / 1000, trials);
}

// Kill while a client flips the active version between 1 and 2 back to back: after restart the
// active version is the last acknowledged one or the one in flight, and it serves.
TEST_F(Faults, KillDuringActivation) {
  ASSERT_NO_FATAL_FAILURE(MakeModel(2));
  int64_t activations = 0;
  RunActivationTrials([&](int, ChildServer& server, const Connection& c,
                          const fmpc::v1::ListRuleSetsResponse& before) {
    std::atomic<bool> stop{false};
    std::atomic<int64_t> acked{before.active_version()};
    std::atomic<int64_t> in_flight{0};
    std::atomic<int64_t> count{0};
    std::thread flipper([&] {
      while (!stop.load()) {
        const int64_t next = acked.load() == 1 ? 2 : 1;
        in_flight.store(next);
        fmpc::v1::ActivateRuleSetRequest request;
        request.set_model("plant");
        request.set_version(next);
        fmpc::v1::ActivationResponse response;
        const grpc::Status s =
            CallUnary(c, c.models(), &fmpc::v1::Models::Stub::ActivateRuleSet, request, &response);
        if (!s.ok()) return;
        acked.store(response.active_version());
        count.fetch_add(1);
      }
    });
    while (count.load() < 1) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    SleepMicros(Uniform(0, 100000));
    const std::string integrity = KillAndCheckIntegrity(server);
    stop.store(true);
    flipper.join();
    activations += count.load();
    return TrialOutcome{integrity, {acked.load(), in_flight.load()}};
  });
  const int trials = Trials();
  std::printf("FAULTS scenario=activation trials=%d acknowledged_activations=%lld held=%d\n",
              trials, static_cast<long long>(activations), trials);
}

// WAL checkpoints: the server runs with storage.wal_autocheckpoint_pages = 8, so a checkpoint
// follows every few commits of the ingest load; half the trials kill -9 mid-load, the other half
// send SIGTERM and kill -9 0–30 ms later, inside the drain or the final checkpoint at close.
TEST_F(Faults, KillDuringCheckpoint) {
  const std::string config = CheckpointConfig(8);
  std::vector<int64_t> acked;
  int64_t next_call = 0;
  const int trials = Trials();
  int during_close = 0;
  for (int trial = 0; trial < trials; ++trial) {
    ChildServer server({"--config", config}, log_path());
    ASSERT_TRUE(server.Start()) << server.log();
    AckingIngestClient client(server.address(), "", next_call);
    while (client.acked_count() < 2 && !client.stopped_early()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    SleepMicros(Uniform(0, 100000));
    if (trial % 2 == 1) {
      server.Signal(SIGTERM);
      SleepMicros(Uniform(0, 30000));
      ++during_close;
    }
    server.Signal(SIGKILL);
    server.Wait(std::chrono::seconds(10));
    ASSERT_NO_FATAL_FAILURE(StopAndVerifyAcknowledged(client, acked, next_call, trial));
  }
  // Checkpoints did run: the main file holds far more than the empty schema.
  struct stat st {};
  ASSERT_EQ(stat(db_.c_str(), &st), 0);
  EXPECT_GT(st.st_size, 64 * 1024) << "no checkpoint copied pages into the database file";
  std::printf(
      "FAULTS scenario=checkpoint trials=%d acknowledged_calls=%zu sigterm_then_kill=%d "
      "db_bytes=%lld held=%d\n",
      trials, acked.size(), during_close, static_cast<long long>(st.st_size), trials);
}

// The disk fills up (RLIMIT_FSIZE of the server process, so a write past 3 MiB fails with EFBIG
// as a full file system fails with ENOSPC): Ingest answers RESOURCE_EXHAUSTED naming the cause,
// the server stays up and healthy, nothing acknowledged is lost, and once space returns (the
// limit lifted in the running process) ingest succeeds again; integrity ok throughout.
TEST_F(Faults, DiskFullIsAClearErrorAndIngestRecoversWhenSpaceReturns) {
  ChildServer server({"--db", db_}, log_path(), /*fsize_limit_bytes=*/3 << 20);
  ASSERT_TRUE(server.Start()) << server.log();
  std::unique_ptr<Connection> c = ConnectTo(server);
  std::vector<int64_t> acked;
  int64_t call = 0;
  grpc::Status failure;
  auto ingest = [&](int64_t k) { return IngestCall(*c, k); };
  for (; call < 20000; ++call) {
    grpc::Status s = ingest(call);
    if (!s.ok()) {
      failure = s;
      break;
    }
    acked.push_back(call);
  }
  ASSERT_FALSE(failure.ok()) << "3 MiB never filled up";
  EXPECT_EQ(failure.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << failure.error_message();
  EXPECT_THAT(failure.error_message(), HasSubstr("out of space"));
  // Still full: the next call fails the same way, and the server is alive and healthy.
  grpc::Status again = ingest(++call);
  EXPECT_EQ(again.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << again.error_message();
  EXPECT_TRUE(testing::IsServing(*c));

  ASSERT_TRUE(server.RaiseFileSizeLimit());
  int64_t recovered = 0;
  for (int i = 0; i < 5; ++i) {
    grpc::Status s = ingest(++call);
    ASSERT_TRUE(s.ok()) << "after space returned: " << s.error_message();
    acked.push_back(call);
    ++recovered;
  }
  server.Signal(SIGTERM);
  const int status = server.Wait(std::chrono::seconds(30));
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status);
  EXPECT_EQ(WEXITSTATUS(status), 0) << server.log();
  EXPECT_EQ(testing::VerifyFaultSamples(db_, acked, call + 1), "");
  std::printf(
      "FAULTS scenario=disk_full trials=1 acknowledged_before_full=%zu error=\"%s\" "
      "recovered_calls=%lld held=1\n",
      acked.size() - static_cast<size_t>(recovered), failure.error_message().c_str(),
      static_cast<long long>(recovered));
}

// --- faults injected under SQLite (fault_vfs.h) ----------------------------------------------

grpc::Status QueryNewest(const Connection& c, const std::string& tag, int* points) {
  fmpc::v1::QueryRequest request;
  request.add_tags(tag);
  request.set_limit(10);
  request.set_order(fmpc::v1::QUERY_ORDER_DESCENDING);
  fmpc::v1::QueryResponse response;
  grpc::Status s =
      CallUnary(c, c.historian(), &fmpc::v1::Historian::Stub::Query, request, &response);
  *points = response.series_size() == 1 ? response.series(0).points_size() : 0;
  return s;
}

// An I/O error while a rebuild commits its rule set, once on write (EIO) and once on fsync:
// RebuildRuleSet answers UNAVAILABLE naming the I/O error, no half version appears, the old
// version keeps serving, reads and health keep answering, Ingest fails the same clear way; once
// the fault clears the next rebuild and ingest succeed, and the file's integrity is ok.
TEST_F(Faults, IoErrorDuringCommit) {
  ASSERT_NO_FATAL_FAILURE(MakeModel(1));
  int64_t call = 0;
  std::vector<int64_t> acked;
  int64_t active = 1;
  for (const char* fault : {"fail=write error=eio", "fail=sync"}) {
    SCOPED_TRACE(fault);
    ASSERT_TRUE(testing::WriteFaultControl(control_, ""));
    std::unique_ptr<ChildServer> server = ShimServer({"--db", db_});
    ASSERT_TRUE(server->Start()) << server->log();
    std::unique_ptr<Connection> c = ConnectTo(*server);
    ASSERT_TRUE(IngestCall(*c, call).ok());
    acked.push_back(call++);
    fmpc::v1::ListRuleSetsResponse before;
    ASSERT_EQ(ListRuleSets(*c, &before), "");

    const long hits = testing::FaultHits(control_);
    ASSERT_TRUE(testing::WriteFaultControl(control_, fault));
    absl::StatusOr<fmpc::v1::BuildStatistics> failed = testing::Rebuild(*c, "plant");
    EXPECT_GT(testing::FaultHits(control_), hits) << "the shim injected nothing";
    ASSERT_FALSE(failed.ok()) << "the rebuild committed through an I/O error";
    EXPECT_EQ(failed.status().code(), absl::StatusCode::kUnavailable) << failed.status();
    std::printf("FAULTS %s: rebuild: %s\n", fault, std::string(failed.status().message()).c_str());
    EXPECT_THAT(failed.status().message(), HasSubstr("I/O error"));
    grpc::Status during = IngestCall(*c, call++);
    EXPECT_EQ(during.error_code(), grpc::StatusCode::UNAVAILABLE) << during.error_message();
    EXPECT_THAT(during.error_message(), HasSubstr("I/O error"));
    std::printf("FAULTS %s: ingest: %s\n", fault, during.error_message().c_str());

    // Reads go on: the versions are the ones before, the active one serves, Query and health.
    fmpc::v1::ListRuleSetsResponse after;
    ASSERT_EQ(ListRuleSets(*c, &after), "");
    EXPECT_EQ(after.rule_sets_size(), before.rule_sets_size()) << "a half version appeared";
    ASSERT_EQ(CheckActiveServes(*server, {active}), "");
    int points = 0;
    EXPECT_TRUE(QueryNewest(*c, testing::kFaultTagA, &points).ok());
    EXPECT_EQ(points, 10);
    EXPECT_TRUE(testing::IsServing(*c));

    // The device recovers: writes succeed again without a restart.
    ASSERT_TRUE(testing::WriteFaultControl(control_, ""));
    absl::StatusOr<fmpc::v1::BuildStatistics> built = testing::Rebuild(*c, "plant");
    ASSERT_TRUE(built.ok()) << built.status();
    fmpc::v1::ListRuleSetsResponse rebuilt;
    ASSERT_EQ(ListRuleSets(*c, &rebuilt), "");
    active = rebuilt.active_version();
    EXPECT_EQ(rebuilt.rule_sets_size(), before.rule_sets_size() + 1);
    ASSERT_EQ(CheckActiveServes(*server, {active}), "");
    ASSERT_TRUE(IngestCall(*c, call).ok());
    acked.push_back(call++);
    server->Signal(SIGTERM);
    const int status = server->Wait(std::chrono::seconds(30));
    ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status);
    EXPECT_EQ(WEXITSTATUS(status), 0) << server->log();
    ASSERT_EQ(testing::VerifyFaultSamples(db_, acked, call), "");
  }
  std::printf("FAULTS scenario=io_error_during_commit trials=2 injected=%ld held=2\n",
              testing::FaultHits(control_));
}

// The database file cannot be written while the WAL can (checkpoints fail with ENOSPC):
// every commit still succeeds and is acknowledged, reads serve, the server logs the failing
// checkpoint (rate-limited) and, once space returns, that checkpoints work again; nothing
// acknowledged is lost and integrity is ok.
TEST_F(Faults, DiskFullDuringCheckpoint) {
  std::unique_ptr<ChildServer> server = ShimServer({"--config", CheckpointConfig(8)});
  ASSERT_TRUE(server->Start()) << server->log();
  std::unique_ptr<Connection> c = ConnectTo(*server);
  int64_t call = 0;
  std::vector<int64_t> acked;
  ASSERT_TRUE(IngestCall(*c, call).ok());
  acked.push_back(call++);
  struct stat db_before {};
  ASSERT_EQ(stat(db_.c_str(), &db_before), 0);

  ASSERT_TRUE(testing::WriteFaultControl(control_, "fail=write file=main error=enospc"));
  for (int i = 0; i < 40; ++i, ++call) {
    grpc::Status s = IngestCall(*c, call);
    ASSERT_TRUE(s.ok()) << "call " << call << ": " << s.error_message();
    acked.push_back(call);
  }
  const long injected = testing::FaultHits(control_);
  EXPECT_GT(injected, 0) << "no checkpoint tried to write the database file";
  int points = 0;
  EXPECT_TRUE(QueryNewest(*c, testing::kFaultTagB, &points).ok());
  EXPECT_EQ(points, 10);
  struct stat db_full {};
  struct stat wal_full {};
  ASSERT_EQ(stat(db_.c_str(), &db_full), 0);
  ASSERT_EQ(stat((db_ + "-wal").c_str(), &wal_full), 0);
  EXPECT_EQ(db_full.st_size, db_before.st_size) << "a checkpoint wrote through the full disk";
  const std::string warned = server->log();
  EXPECT_THAT(warned, HasSubstr("event=checkpoint_failed"));
  EXPECT_THAT(warned, HasSubstr("out of space"));

  ASSERT_TRUE(testing::WriteFaultControl(control_, ""));
  for (int i = 0; i < 10; ++i, ++call) {
    ASSERT_TRUE(IngestCall(*c, call).ok());
    acked.push_back(call);
  }
  EXPECT_THAT(server->log(), HasSubstr("event=checkpoint_recovered"));
  struct stat db_after {};
  ASSERT_EQ(stat(db_.c_str(), &db_after), 0);
  EXPECT_GT(db_after.st_size, db_full.st_size) << "checkpoints did not resume";
  server->Signal(SIGTERM);
  const int status = server->Wait(std::chrono::seconds(30));
  ASSERT_TRUE(WIFEXITED(status)) << DescribeWaitStatus(status);
  EXPECT_EQ(WEXITSTATUS(status), 0) << server->log();
  ASSERT_EQ(testing::VerifyFaultSamples(db_, acked, call), "");
  std::printf(
      "FAULTS scenario=disk_full_during_checkpoint trials=1 acknowledged_calls=%zu "
      "injected=%ld wal_bytes_while_full=%lld held=1\n",
      acked.size(), injected, static_cast<long long>(wal_full.st_size));
}

// Power loss: the server runs over the shim's page cache (writes reach the file only when
// synced, a random quarter earlier), ingests back to back, checkpoints every 8 pages and
// rebuilds; kill -9 at a random moment loses everything not yet synced. After each: integrity
// ok, every acknowledged sample present, no half batch, and the active rule set is the one
// before or a complete new one (the acknowledged one if the client saw it).
TEST_F(Faults, PowerLossKeepsAcknowledged) {
  ASSERT_NO_FATAL_FAILURE(MakeModel(1));
  const std::string config = CheckpointConfig(8);
  std::vector<int64_t> acked;
  int64_t next_call = 0;
  const int trials = Trials();
  int rebuilds_acknowledged = 0;
  for (int trial = 0; trial < trials; ++trial) {
    std::unique_ptr<ChildServer> server =
        ShimServer({"--config", config}, seed_ + static_cast<unsigned>(trial) + 1);
    ASSERT_TRUE(server->Start()) << server->log();
    std::unique_ptr<Connection> c = ConnectTo(*server);
    fmpc::v1::ListRuleSetsResponse before;
    ASSERT_EQ(ListRuleSets(*c, &before), "");
    int64_t newest = 0;
    for (const auto& info : before.rule_sets()) newest = std::max(newest, info.version());
    AckingIngestClient client(server->address(), "", next_call);
    std::atomic<int64_t> acked_version{0};
    std::thread rebuild = StartRebuild(*c, &acked_version);
    while (client.acked_count() < 1 && !client.stopped_early()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    SleepMicros(Uniform(0, std::max(50000, rebuild_us_ * 2)));
    server->Signal(SIGKILL);
    server->Wait(std::chrono::seconds(10));
    rebuild.join();
    ASSERT_NO_FATAL_FAILURE(StopAndVerifyAcknowledged(client, acked, next_call, trial));
    std::vector<int64_t> allowed = {before.active_version(), newest + 1};
    if (acked_version.load() != 0) {
      allowed = {acked_version.load()};
      ++rebuilds_acknowledged;
    }
    ChildServer check({"--db", db_}, log_path());
    ASSERT_TRUE(check.Start()) << check.log();
    ASSERT_EQ(CheckActiveServes(check, allowed), "") << "trial " << trial;
    check.Signal(SIGTERM);
    ASSERT_TRUE(WIFEXITED(check.Wait(std::chrono::seconds(30))));
  }
  std::printf(
      "FAULTS scenario=power_loss trials=%d acknowledged_calls=%zu "
      "rebuilds_acknowledged=%d held=%d\n",
      trials, acked.size(), rebuilds_acknowledged, trials);
}

// The power-loss shim is not a no-op: with synchronous = normal (the WAL is synced only at
// checkpoints, which the default 4000 pages never reach here) a power loss loses acknowledged
// samples — the reason synchronous = full is the default.
TEST_F(Faults, PowerLossLosesAcknowledgedWritesUnderSynchronousNormal) {
  std::unique_ptr<ChildServer> server =
      ShimServer({"--config", CheckpointConfig(4000, "normal")}, seed_ + 1);
  ASSERT_TRUE(server->Start()) << server->log();
  std::unique_ptr<Connection> c = ConnectTo(*server);
  std::vector<int64_t> acked;
  for (int64_t call = 0; call < 5; ++call) {
    ASSERT_TRUE(IngestCall(*c, call).ok());
    acked.push_back(call);
  }
  server->Signal(SIGKILL);
  server->Wait(std::chrono::seconds(10));
  EXPECT_THAT(testing::VerifyFaultSamples(db_, acked, 5), HasSubstr("is missing"));
}

}  // namespace
}  // namespace fmpc
