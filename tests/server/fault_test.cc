// kill -9 of fmpc-server at random points of ingest, rule-set rebuild, activation and WAL
// checkpoint; the disk filling up. Each scenario runs FMPC_FAULT_TRIALS trials (default 5; the
// long run is deploy/faults.sh, 20) on one database file, the server restarted after each kill.
// After every kill: PRAGMA integrity_check is ok, every acknowledged sample is present, and the
// active rule set is a complete version that serves Predict (no half rule set).
//
// Randomness: FMPC_FAULT_SEED (default: the clock) seeds the kill moments; the seed is printed
// so a failure can be replayed. Each scenario prints one "FAULTS ..." line for the script.
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "storage/sqlite_store.h"
#include "tests/server/child_server.h"
#include "tests/server/fault_support.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::fmpc::testing::AckingIngestClient;
using ::fmpc::testing::ChildServer;
using ::fmpc::testing::DescribeWaitStatus;
using ::fmpc::testing::TempDir;
using ::testing::HasSubstr;

int Trials() {
  const char* text = std::getenv("FMPC_FAULT_TRIALS");
  const int n = text != nullptr ? std::atoi(text) : 0;
  return n > 0 ? n : 5;
}

unsigned Seed() {
  const char* text = std::getenv("FMPC_FAULT_SEED");
  if (text != nullptr && *text != '\0') return static_cast<unsigned>(std::strtoul(text, nullptr, 10));
  return static_cast<unsigned>(std::chrono::steady_clock::now().time_since_epoch().count());
}

class Faults : public ::testing::Test {
 protected:
  void SetUp() override {
    seed_ = Seed();
    random_.seed(seed_);
    std::printf("FMPC_FAULT_SEED=%u FMPC_FAULT_TRIALS=%d\n", seed_, Trials());
    db_ = dir_.path() + "/fmpc.db";
  }

  std::string log_path() const { return dir_.path() + "/server.log"; }
  int Uniform(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(random_); }
  void SleepMicros(int us) { std::this_thread::sleep_for(std::chrono::microseconds(us)); }

  std::unique_ptr<Connection> ConnectTo(const ChildServer& server) {
    ClientOptions options;
    options.server = server.address();
    options.default_timeout = std::chrono::milliseconds(20000);
    absl::StatusOr<std::unique_ptr<Connection>> c = Connection::Connect(options);
    EXPECT_TRUE(c.ok()) << c.status();
    return c.ok() ? *std::move(c) : nullptr;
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
    auto context = c.NewContext();
    grpc::Status s = c.models().ListRuleSets(context.get(), list, out);
    return s.ok() ? "" : "ListRuleSets: " + s.error_message();
  }

  // After a restart: the model's active version is `expected` (any of them), it serves Predict,
  // and every listed version is complete.
  std::string CheckActiveServes(const ChildServer& server, const std::vector<int64_t>& expected,
                                int64_t* active_out = nullptr) {
    std::unique_ptr<Connection> c = ConnectTo(server);
    if (c == nullptr) return "no connection";
    fmpc::v1::ListRuleSetsRequest list;
    list.set_model("plant");
    fmpc::v1::ListRuleSetsResponse sets;
    auto context = c->NewContext();
    grpc::Status s = c->models().ListRuleSets(context.get(), list, &sets);
    if (!s.ok()) return "ListRuleSets: " + s.error_message();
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
    fmpc::v1::PredictRequest predict;
    predict.set_model("plant");
    predict.set_horizon(5);
    auto* u = predict.add_planned_inputs();
    u->set_tag("u");
    u->add_values(0.5);
    fmpc::v1::PredictResponse response;
    auto pc = c->NewContext();
    s = c->control().Predict(pc.get(), predict, &response);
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

  TempDir dir_;
  std::string db_;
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
    client.Stop();
    ASSERT_THAT(client.unexpected(), ::testing::IsEmpty());
    acked.insert(acked.end(), client.acked().begin(), client.acked().end());
    next_call = client.next_call();
    ASSERT_EQ(testing::VerifyFaultSamples(db_, acked, next_call), "") << "trial " << trial;
  }
  std::printf("FAULTS scenario=ingest trials=%d acknowledged_calls=%zu held=%d\n", trials,
              acked.size(), trials);
}

// Kill at a random moment of a RebuildRuleSet (0–3× a rebuild's duration after it started; every
// fourth trial right after the client saw it finish):
// after restart the active version is the previous one, or the new one if its (atomic)
// store-and-activate committed — and exactly the new one when the client saw it done.
// The Rebuild.AtomicActivation: the rebuild-kill trials above.
using Rebuild = Faults;
TEST_F(Rebuild, AtomicActivation) {
  ASSERT_NO_FATAL_FAILURE(MakeModel(1));
  const int trials = Trials();
  int completed = 0;
  for (int trial = 0; trial < trials; ++trial) {
    ChildServer server({"--db", db_}, log_path());
    ASSERT_TRUE(server.Start()) << server.log();
    std::unique_ptr<Connection> c = ConnectTo(server);
    fmpc::v1::ListRuleSetsResponse before;
    ASSERT_EQ(ListRuleSets(*c, &before), "");
    int64_t newest = 0;
    for (const auto& info : before.rule_sets()) newest = std::max(newest, info.version());
    std::atomic<int64_t> acked_version{0};
    std::thread rebuild([&] {
      fmpc::v1::RebuildRuleSetRequest request;
      request.set_model("plant");
      auto context = c->NewContext();
      auto reader = c->models().RebuildRuleSet(context.get(), request);
      fmpc::v1::RebuildEvent event;
      int64_t done_version = 0;
      while (reader->Read(&event)) {
        if (event.has_done() && event.done().activated()) {
          done_version = event.done().rule_set_version();
        }
      }
      if (reader->Finish().ok()) acked_version.store(done_version);
    });
    // Every fourth trial kills right after the client saw the build finish (the acknowledged
    // branch); the others at a random moment of the build.
    const bool after_ack = trial % 4 == 3;
    if (after_ack) {
      rebuild.join();
    } else {
      SleepMicros(Uniform(0, std::max(20000, rebuild_us_ * 3)));
    }
    const std::string integrity = KillAndCheckIntegrity(server);
    if (!after_ack) rebuild.join();
    ASSERT_EQ(integrity, "") << "trial " << trial;
    std::vector<int64_t> allowed = {before.active_version(), newest + 1};
    if (acked_version.load() != 0) {
      allowed = {acked_version.load()};
      ++completed;
    }
    ASSERT_TRUE(server.Start()) << server.log();
    ASSERT_EQ(CheckActiveServes(server, allowed), "") << "trial " << trial;
    server.Signal(SIGKILL);
    server.Wait(std::chrono::seconds(10));
  }
  std::printf(
      "FAULTS scenario=rebuild trials=%d completed_before_kill=%d first_rebuild_ms=%d held=%d\n",
      trials, completed, rebuild_us_ / 1000, trials);
}

// Kill while a client flips the active version between 1 and 2 back to back: after restart the
// active version is the last acknowledged one or the one in flight, and it serves.
TEST_F(Faults, KillDuringActivation) {
  ASSERT_NO_FATAL_FAILURE(MakeModel(2));
  const int trials = Trials();
  int64_t activations = 0;
  for (int trial = 0; trial < trials; ++trial) {
    ChildServer server({"--db", db_}, log_path());
    ASSERT_TRUE(server.Start()) << server.log();
    std::unique_ptr<Connection> c = ConnectTo(server);
    std::atomic<bool> stop{false};
    std::atomic<int64_t> acked{0};
    std::atomic<int64_t> in_flight{0};
    std::atomic<int64_t> count{0};
    fmpc::v1::ListRuleSetsResponse before;
    ASSERT_EQ(ListRuleSets(*c, &before), "");
    acked.store(before.active_version());
    std::thread flipper([&] {
      while (!stop.load()) {
        const int64_t next = acked.load() == 1 ? 2 : 1;
        in_flight.store(next);
        fmpc::v1::ActivateRuleSetRequest request;
        request.set_model("plant");
        request.set_version(next);
        fmpc::v1::ActivationResponse response;
        auto context = c->NewContext();
        if (!c->models().ActivateRuleSet(context.get(), request, &response).ok()) return;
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
    ASSERT_EQ(integrity, "") << "trial " << trial;
    ASSERT_TRUE(server.Start()) << server.log();
    ASSERT_EQ(CheckActiveServes(server, {acked.load(), in_flight.load()}), "")
        << "trial " << trial;
    server.Signal(SIGKILL);
    server.Wait(std::chrono::seconds(10));
  }
  std::printf("FAULTS scenario=activation trials=%d acknowledged_activations=%lld held=%d\n",
              trials, static_cast<long long>(activations), trials);
}

// WAL checkpoints: the server runs with storage.wal_autocheckpoint_pages = 8, so a checkpoint
// follows every few commits of the ingest load; half the trials kill -9 mid-load, the other half
// send SIGTERM and kill -9 0–30 ms later, inside the drain or the final checkpoint at close.
TEST_F(Faults, KillDuringCheckpoint) {
  const std::string config = dir_.path() + "/fmpc.toml";
  {
    std::FILE* f = std::fopen(config.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fprintf(f,
                 "db = \"%s\"\nlisten = \"127.0.0.1:0\"\n[storage]\n"
                 "wal_autocheckpoint_pages = 8\n",
                 db_.c_str());
    std::fclose(f);
  }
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
    client.Stop();
    ASSERT_THAT(client.unexpected(), ::testing::IsEmpty());
    acked.insert(acked.end(), client.acked().begin(), client.acked().end());
    next_call = client.next_call();
    ASSERT_EQ(testing::VerifyFaultSamples(db_, acked, next_call), "") << "trial " << trial;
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
  auto ingest = [&](int64_t k) {
    auto context = c->NewContext();
    fmpc::v1::IngestResponse response;
    auto writer = c->historian().Ingest(context.get(), &response);
    for (int j = 0; j < testing::kBatchesPerCall; ++j) writer->Write(testing::FaultBatch(k, j));
    writer->WritesDone();
    return writer->Finish();
  };
  for (; call < 20000; ++call) {
    grpc::Status s = ingest(call);
    if (!s.ok()) {
      failure = s;
      break;
    }
    acked.push_back(call);
  }
  ASSERT_FALSE(failure.ok()) << "3 MiB never filled up";
  EXPECT_EQ(failure.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED)
      << failure.error_message();
  EXPECT_THAT(failure.error_message(), HasSubstr("out of space"));
  // Still full: the next call fails the same way, and the server is alive and healthy.
  grpc::Status again = ingest(++call);
  EXPECT_EQ(again.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << again.error_message();
  grpc::health::v1::HealthCheckResponse health;
  auto hc = c->NewContext();
  ASSERT_TRUE(c->health().Check(hc.get(), {}, &health).ok());
  EXPECT_EQ(health.status(), grpc::health::v1::HealthCheckResponse::SERVING);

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
  std::printf("FAULTS scenario=disk_full trials=1 acknowledged_before_full=%zu error=\"%s\" "
              "recovered_calls=%lld held=1\n",
              acked.size() - static_cast<size_t>(recovered), failure.error_message().c_str(),
              static_cast<long long>(recovered));
}

}  // namespace
}  // namespace fmpc
