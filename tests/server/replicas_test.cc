// Two fmpc-server processes (replicas) on one PostgreSQL database, each a child process of the
// test (child_server.h), killed with SIGKILL where the test says so: samples ingested through
// one are read through the other, a model changed through one is served by the other within
// 1 s, one rebuild of a model runs at a time across both, a replica killed mid-rebuild leaves
// no half rule set and no lock behind, and a control loop on one channel to both keeps getting
// its moves when the replica serving it dies.
//
// Without a PostgreSQL test cluster (FMPC_TEST_POSTGRES_URL, testing/postgres.h) every test
// skips, saying so.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <latch>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <tuple>
#include <utility>
#include <vector>

#include "testing/postgres.h"
#include "tests/server/child_server.h"
#include "tests/server/test_server.h"

namespace fmpc::testing {
namespace {

using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

constexpr char kReplicaA[] = "fmpc-a";
constexpr char kReplicaB[] = "fmpc-b";
constexpr char kModel[] = "loop";
// How long a change made through one replica may take to be served by the other.
constexpr auto kPropagation = std::chrono::seconds(1);
// History long enough that a rebuild lasts well beyond the moment two of them start.
constexpr int kLongHistory = 20000;

class Replicas : public ::testing::Test {
 protected:
  void SetUp() override {
    std::optional<std::string> url = FreshPostgresDatabase();
    if (!url) GTEST_SKIP() << kNoPostgres;
    url_ = *url;
  }

  // fmpc-server on the test database as replica `name`, serving; its log is <name>.log.
  std::unique_ptr<ChildServer> StartReplica(const std::string& name) {
    auto server = std::make_unique<ChildServer>(
        std::vector<std::string>{"--db", url_, "--replica-name", name}, dir_.File(name + ".log"));
    EXPECT_TRUE(server->Start()) << name << ": " << server->log();
    return server;
  }

  static std::unique_ptr<Connection> ConnectTo(const ChildServer& server) {
    return testing::ConnectTo(server, std::chrono::milliseconds(60000));
  }

  struct BothReplicas {
    std::unique_ptr<ChildServer> a, b;
    std::unique_ptr<Connection> ca, cb;  // to a and to b
  };
  // Replicas A and B serving, and a connection to each.
  BothReplicas StartBothReplicas() {
    BothReplicas both;
    both.a = StartReplica(kReplicaA);
    both.b = StartReplica(kReplicaB);
    both.ca = ConnectTo(*both.a);
    both.cb = ConnectTo(*both.b);
    return both;
  }

  // `samples` of FirstOrderPlantData ingested and the first-order model created, through `c`.
  static void MakeModelWithHistory(const Connection& c, int samples) {
    absl::StatusOr<fmpc::v1::IngestResponse> ingested =
        IngestBatches(c, FirstOrderPlantData(samples));
    ASSERT_TRUE(ingested.ok()) << ingested.status();
    ASSERT_EQ(ingested->accepted(), 2 * samples);
    const grpc::Status created = CreateModel(c, FirstOrderModel(kModel));
    ASSERT_TRUE(created.ok()) << created.error_message();
  }

  // Predict of the model through `c` (explicit `version`, 0 = the active one).
  static grpc::Status PredictOn(const Connection& c, int64_t version,
                                fmpc::v1::PredictResponse* response) {
    fmpc::v1::PredictRequest request = PredictRequestOf(kModel, 5, "u", 0.5);
    request.set_rule_set_version(version);
    return CallUnary(c, c.control(), &fmpc::v1::Control::Stub::Predict, request, response);
  }

  // Polls Predict through `c` until it answers with `version`, at most until `deadline`.
  static bool ServesVersionBy(const Connection& c, int64_t version, Clock::time_point deadline) {
    for (;;) {
      fmpc::v1::PredictResponse response;
      if (PredictOn(c, 0, &response).ok() && response.rule_set_version() == version) return true;
      if (Clock::now() >= deadline) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }

  static fmpc::v1::ListRuleSetsResponse ListRuleSets(const Connection& c) {
    fmpc::v1::ListRuleSetsRequest request;
    request.set_model(kModel);
    fmpc::v1::ListRuleSetsResponse response;
    const grpc::Status s =
        CallUnary(c, c.models(), &fmpc::v1::Models::Stub::ListRuleSets, request, &response);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return response;
  }

  TempDir dir_;
  std::string url_;
};

TEST_F(Replicas, IngestOnOneReadOnOther) {
  auto [a, b, ca, cb] = StartBothReplicas();
  constexpr int kSamples = 5000;
  const std::vector<fmpc::v1::IngestBatch> data = FirstOrderPlantData(kSamples);
  absl::StatusOr<fmpc::v1::IngestResponse> ingested = IngestBatches(*ca, data);
  ASSERT_TRUE(ingested.ok()) << ingested.status();
  ASSERT_EQ(ingested->accepted(), 2 * kSamples);

  // Answered means committed: B reads every sample at once, no waiting.
  std::map<std::string, std::vector<std::pair<int64_t, double>>> sent;
  for (const fmpc::v1::Sample& s : data[0].samples()) {
    sent[s.tag()].emplace_back(s.timestamp_us(), s.value());
  }
  for (const auto& [tag, points] : sent) {
    fmpc::v1::QueryRequest query;
    query.add_tags(tag);
    query.set_limit(2 * kSamples);
    fmpc::v1::QueryResponse answer;
    const grpc::Status s =
        CallUnary(*cb, cb->historian(), &fmpc::v1::Historian::Stub::Query, query, &answer);
    ASSERT_TRUE(s.ok()) << s.error_message();
    ASSERT_EQ(answer.series_size(), 1);
    ASSERT_EQ(answer.series(0).points_size(), kSamples) << tag;
    for (int i = 0; i < kSamples; ++i) {
      ASSERT_EQ(answer.series(0).points(i).timestamp_us(), points[i].first) << tag << " " << i;
      ASSERT_EQ(answer.series(0).points(i).value(), points[i].second) << tag << " " << i;
    }
  }
}

TEST_F(Replicas, RebuildOnOneServedByOther) {
  auto [a, b, ca, cb] = StartBothReplicas();
  MakeModelWithHistory(*ca, 600);
  // B knows the model (without a rule set) before the rebuild, so the new version reaches B
  // by its refresh, not by a first read on a miss.
  fmpc::v1::PredictResponse before;
  EXPECT_EQ(PredictOn(*cb, 0, &before).error_code(), grpc::StatusCode::FAILED_PRECONDITION);

  for (int64_t expected = 1; expected <= 2; ++expected) {
    absl::StatusOr<fmpc::v1::BuildStatistics> built = Rebuild(*ca, kModel);
    const Clock::time_point finished = Clock::now();
    ASSERT_TRUE(built.ok()) << built.status();
    ASSERT_EQ(built->rule_set_version(), expected);
    EXPECT_TRUE(ServesVersionBy(*cb, expected, finished + kPropagation))
        << "B does not serve version " << expected << " 1 s after A's rebuild finished";
  }
}

// Activation, rollback and deletion through A, each served by B within 1 s; a model created
// through A a moment ago is served by B at once.
TEST_F(Replicas, ActivationRollbackAndDeletionReachTheOther) {
  auto [a, b, ca, cb] = StartBothReplicas();
  MakeModelWithHistory(*ca, 600);
  ASSERT_TRUE(Rebuild(*ca, kModel).ok());
  // Answered at once: by the other replica's refresh, or before it by its read of the store
  // when its cached model has no active rule set yet.
  fmpc::v1::PredictResponse first;
  ASSERT_TRUE(PredictOn(*cb, 0, &first).ok());
  EXPECT_EQ(first.rule_set_version(), 1);
  ASSERT_TRUE(Rebuild(*ca, kModel).ok());
  ASSERT_TRUE(ServesVersionBy(*cb, 2, Clock::now() + kPropagation)) << "second rebuild";

  fmpc::v1::RollbackRuleSetRequest rollback;
  rollback.set_model(kModel);
  fmpc::v1::ActivationResponse rolled;
  ASSERT_TRUE(
      CallUnary(*ca, ca->models(), &fmpc::v1::Models::Stub::RollbackRuleSet, rollback, &rolled)
          .ok());
  ASSERT_EQ(rolled.active_version(), 1);
  EXPECT_TRUE(ServesVersionBy(*cb, 1, Clock::now() + kPropagation)) << "rollback";

  fmpc::v1::ActivateRuleSetRequest activate;
  activate.set_model(kModel);
  activate.set_version(2);
  fmpc::v1::ActivationResponse activated;
  ASSERT_TRUE(
      CallUnary(*ca, ca->models(), &fmpc::v1::Models::Stub::ActivateRuleSet, activate, &activated)
          .ok());
  EXPECT_TRUE(ServesVersionBy(*cb, 2, Clock::now() + kPropagation)) << "activation";

  fmpc::v1::DeleteModelRequest del;
  del.set_name(kModel);
  fmpc::v1::DeleteModelResponse deleted;
  ASSERT_TRUE(
      CallUnary(*ca, ca->models(), &fmpc::v1::Models::Stub::DeleteModel, del, &deleted).ok());
  const Clock::time_point deadline = Clock::now() + kPropagation;
  grpc::Status after_delete;
  do {
    fmpc::v1::PredictResponse ignored;
    after_delete = PredictOn(*cb, 0, &ignored);
  } while (after_delete.error_code() != grpc::StatusCode::NOT_FOUND && Clock::now() < deadline);
  EXPECT_EQ(after_delete.error_code(), grpc::StatusCode::NOT_FOUND) << "deletion";
}

TEST_F(Replicas, OneRebuildAtATime) {
  auto [a, b, ca, cb] = StartBothReplicas();
  MakeModelWithHistory(*ca, kLongHistory);

  std::latch go(2);
  grpc::Status status[2];
  fmpc::v1::BuildStatistics done[2];
  const Connection* connections[2] = {ca.get(), cb.get()};
  std::vector<std::thread> rebuilds;
  for (int i = 0; i < 2; ++i) {
    rebuilds.emplace_back([&, i] {
      fmpc::v1::RebuildRuleSetRequest request;
      request.set_model(kModel);
      request.set_force_activation(true);
      go.arrive_and_wait();
      status[i] = RebuildStream(*connections[i], request, &done[i]);
    });
  }
  for (std::thread& t : rebuilds) t.join();

  ASSERT_NE(status[0].ok(), status[1].ok())
      << "exactly one rebuild must win; A: " << status[0].error_message()
      << "; B: " << status[1].error_message();
  const int winner = status[0].ok() ? 0 : 1;
  const grpc::Status& refused = status[1 - winner];
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::FAILED_PRECONDITION) << refused.error_message();
  EXPECT_THAT(refused.error_message(),
              HasSubstr(std::string("replica '") + (winner == 0 ? kReplicaA : kReplicaB) + "'"));
  EXPECT_EQ(done[winner].rule_set_version(), 1);
  const fmpc::v1::ListRuleSetsResponse sets = ListRuleSets(*cb);
  ASSERT_EQ(sets.rule_sets_size(), 1) << "only the winner stores a version";
  EXPECT_EQ(sets.active_version(), 1);
}

// A rebuild through `c`, retried while the model's lock is still held by a replica just
// killed: the lock is a session lock of that replica's connection, which the database ends when
// it sees the connection gone (at once for a kill -9 on this host; up to 10 s are allowed).
absl::StatusOr<fmpc::v1::BuildStatistics> RebuildOnceTheLockIsFree(const Connection& c) {
  const Clock::time_point give_up = Clock::now() + std::chrono::seconds(10);
  for (;;) {
    absl::StatusOr<fmpc::v1::BuildStatistics> built = Rebuild(c, kModel);
    if (built.ok() || !absl::IsFailedPrecondition(built.status()) || Clock::now() >= give_up) {
      return built;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

// Each trial kills A at a phase of its rebuild: in the middle of the build, and as it starts
// writing the version. B then lists only complete versions, each of which predicts, and can
// rebuild the model itself: the lock died with A.
TEST_F(Replicas, KillOneDuringRebuildNoHalfRuleSet) {
  std::unique_ptr<ChildServer> b = StartReplica(kReplicaB);
  std::unique_ptr<Connection> cb = ConnectTo(*b);
  MakeModelWithHistory(*cb, kLongHistory);
  ASSERT_TRUE(Rebuild(*cb, kModel).ok());  // a complete version to begin with

  for (const fmpc::v1::RebuildPhase kill_at :
       {fmpc::v1::REBUILD_PHASE_FRACTAL, fmpc::v1::REBUILD_PHASE_STORING}) {
    SCOPED_TRACE(fmpc::v1::RebuildPhase_Name(kill_at));
    std::unique_ptr<ChildServer> a = StartReplica(kReplicaA);
    std::unique_ptr<Connection> ca = ConnectTo(*a);
    fmpc::v1::RebuildRuleSetRequest request;
    request.set_model(kModel);
    request.set_force_activation(true);
    auto context = ca->NewContext();
    auto reader = ca->models().RebuildRuleSet(context.get(), request);
    fmpc::v1::RebuildEvent event;
    bool killed = false;
    while (!killed && reader->Read(&event)) {
      if (event.has_progress() && event.progress().phase() == kill_at) {
        killed = a->Signal(SIGKILL);
      }
    }
    ASSERT_TRUE(killed) << "A's rebuild ended before it reached the phase";
    a->Wait(std::chrono::seconds(10));
    reader->Finish();

    const fmpc::v1::ListRuleSetsResponse sets = ListRuleSets(*cb);
    ASSERT_GE(sets.rule_sets_size(), 1);
    int64_t newest = 0;
    for (const fmpc::v1::RuleSetInfo& info : sets.rule_sets()) {
      newest = std::max(newest, info.version());
      EXPECT_GT(info.statistics().raw_rule_count(), 0) << "version " << info.version();
      fmpc::v1::PredictResponse predicted;
      const grpc::Status s = PredictOn(*cb, info.version(), &predicted);
      ASSERT_TRUE(s.ok()) << "version " << info.version() << ": " << s.error_message();
      ASSERT_EQ(predicted.predicted_outputs_size(), 1);
      EXPECT_EQ(predicted.predicted_outputs(0).values_size(), 5);
    }
    absl::StatusOr<fmpc::v1::BuildStatistics> rebuilt = RebuildOnceTheLockIsFree(*cb);
    ASSERT_TRUE(rebuilt.ok()) << rebuilt.status();
    EXPECT_GT(rebuilt->rule_set_version(), newest);
  }
}

// The loop's period, and what a move must beat: every period gets its move before the next
// period starts, including the period in which the serving replica dies.
constexpr auto kPeriod = std::chrono::milliseconds(1000);
constexpr auto kFirstAttempt = std::chrono::milliseconds(400);

// One call with a deadline of kFirstAttempt and one retry on UNAVAILABLE (the replica went
// away under the call), each attempt ending by `period_end` at the latest.
template <typename Call>
grpc::Status WithOneRetry(Call call, Clock::time_point period_end) {
  auto attempt = [&](Clock::time_point deadline) {
    grpc::ClientContext context;
    // gRPC takes system-clock deadlines.
    context.set_deadline(std::chrono::system_clock::now() + (deadline - Clock::now()));
    context.set_wait_for_ready(true);  // wait through the reconnect to the other replica
    return call(&context);
  };
  grpc::Status status = attempt(std::min(Clock::now() + kFirstAttempt, period_end));
  if (status.error_code() == grpc::StatusCode::UNAVAILABLE) status = attempt(period_end);
  return status;
}

// The plant of FirstOrderPlantData continued from its history's last sample, under control
// through one channel: each period streams u_{k−1} as applied and y_k, then asks for u_k.
class FirstOrderLoop {
 public:
  FirstOrderLoop(const std::shared_ptr<grpc::Channel>& channel, int history)
      : historian_(fmpc::v1::Historian::NewStub(channel)),
        control_(fmpc::v1::Control::NewStub(channel)),
        k_(history) {
    const fmpc::v1::IngestBatch data = FirstOrderPlantData(history)[0];
    y_ = data.samples(data.samples_size() - 2).value();
    u_ = data.samples(data.samples_size() - 1).value();
  }

  // One sample period; the move must come by `period_end`.
  absl::Status Step(Clock::time_point period_end) {
    const int64_t t_us = k_ * 1'000'000;
    y_ = 0.9 * y_ + 0.8 * u_;
    fmpc::v1::IngestBatch batch;
    for (const auto& [tag, value, at] :
         {std::tuple<const char*, double, int64_t>{"u", u_, t_us - 1'000'000}, {"y", y_, t_us}}) {
      fmpc::v1::Sample* s = batch.add_samples();
      s->set_tag(tag);
      s->set_value(value);
      s->set_timestamp_us(at);
    }
    const grpc::Status ingested = WithOneRetry(
        [&](grpc::ClientContext* context) {
          fmpc::v1::IngestResponse response;
          auto writer = historian_->Ingest(context, &response);
          writer->Write(batch);
          writer->WritesDone();
          return writer->Finish();
        },
        period_end);
    if (!ingested.ok()) return absl::UnavailableError("Ingest: " + ingested.error_message());
    fmpc::v1::OptimizeMoveResponse move;
    const grpc::Status moved = WithOneRetry(
        [&](grpc::ClientContext* context) {
          return control_->OptimizeMove(context, MoveRequestOf(kModel, "y", 6.0), &move);
        },
        period_end);
    if (!moved.ok()) return absl::UnavailableError("OptimizeMove: " + moved.error_message());
    if (move.window_end_timestamp_us() != t_us || move.move_size() != 1) {
      return absl::InternalError("the move is not for this period's sample");
    }
    u_ = move.move(0).value();
    ++k_;
    return absl::OkStatus();
  }

 private:
  std::unique_ptr<fmpc::v1::Historian::Stub> historian_;
  std::unique_ptr<fmpc::v1::Control::Stub> control_;
  int64_t k_;
  double y_ = 0;
  double u_ = 0;
};

TEST_F(Replicas, FailoverKeepsTheLoop) {
  auto [a, b, ca, cb] = StartBothReplicas();
  constexpr int kHistory = 600;
  MakeModelWithHistory(*ca, kHistory);
  ASSERT_TRUE(Rebuild(*ca, kModel).ok());
  ASSERT_TRUE(ServesVersionBy(*cb, 1, Clock::now() + kPropagation));

  // One channel listing both replicas: pick_first takes A (listed first) and moves to B when A
  // is gone.
  grpc::ChannelArguments args;
  args.SetLoadBalancingPolicyName("pick_first");
  FirstOrderLoop loop(grpc::CreateCustomChannel("ipv4:" + a->address() + "," + b->address(),
                                                grpc::InsecureChannelCredentials(), args),
                      kHistory);
  constexpr int kPeriods = 12;
  constexpr int kKillAt = 4;  // A dies at the start of this period, before its calls
  const Clock::time_point start = Clock::now();
  std::vector<Clock::time_point> moved_at;
  double kill_period_ms = 0;
  for (int k = 0; k < kPeriods; ++k) {
    const Clock::time_point tick = start + k * kPeriod;
    std::this_thread::sleep_until(tick);
    if (k == kKillAt) {
      ASSERT_TRUE(a->Signal(SIGKILL));
    }
    const absl::Status step = loop.Step(tick + kPeriod);
    ASSERT_TRUE(step.ok()) << "period " << k << ": " << step;
    moved_at.push_back(Clock::now());
    ASSERT_LT(moved_at.back(), tick + kPeriod) << "period " << k << " got its move too late";
    if (k == kKillAt) {
      kill_period_ms = std::chrono::duration<double, std::milli>(moved_at.back() - tick).count();
    }
  }
  double max_gap_ms = 0;
  for (std::size_t k = 1; k < moved_at.size(); ++k) {
    max_gap_ms =
        std::max(max_gap_ms,
                 std::chrono::duration<double, std::milli>(moved_at[k] - moved_at[k - 1]).count());
  }
  std::printf("REPLICAS failover period_ms=%lld move_ms_in_kill_period=%.1f max_gap_ms=%.1f\n",
              static_cast<long long>(kPeriod.count()), kill_period_ms, max_gap_ms);
  EXPECT_TRUE(WIFSIGNALED(a->Wait(std::chrono::seconds(5)))) << "A was not the one killed";
}

}  // namespace
}  // namespace fmpc::testing
