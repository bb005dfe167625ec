// The main job end to end, as a plant operator would run it: a real fmpc-server (loopback, a
// fresh SQLite file), the SISO CSTR as the DCS streaming an identification run to the
// historian, the `fmpc` CLI creating the model from deploy/models/cstr.toml and rebuilding the
// fractal rule set, then Fig. 7 (A_i 1 → 1.05) in closed loop with every NMPC move from
// Control.OptimizeMove (window read from the historian) against the best PID run in the DCS.
// Roles as deployed: the DCS ingests with the historian token and asks for moves with the
// operator token; the CLI uses the admin token.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "fmpc/v1/control.pb.h"
#include "fmpc/v1/historian.pb.h"
#include "fmpc/v1/models.pb.h"
#include "plants/dcs/dcs_session.h"
#include "tests/e2e/e2e_server.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

// Every sample of `tag` in [from_us, to_us), oldest first.
fmpc::v1::TagSeries QueryTag(const Connection& c, const std::string& tag, int64_t from_us,
                             int64_t to_us) {
  auto context = c.NewContext();
  fmpc::v1::QueryRequest request;
  request.add_tags(tag);
  request.set_from_us(from_us);
  request.set_to_us(to_us);
  fmpc::v1::QueryResponse response;
  const grpc::Status s = c.historian().Query(context.get(), request, &response);
  EXPECT_TRUE(s.ok()) << s.error_message();
  return response.series_size() ? response.series(0) : fmpc::v1::TagSeries();
}

// As in tests/plants/closed_loop_nmpc_test.cc: APRBS on T_i, 420 ± 15 K, 4000 samples at
// A_i = 1.00, ending now.
IdentifyOptions CstrIdentification() {
  IdentifyOptions id;
  id.plant = "cstr";
  id.center = {420.0};
  id.amplitude = {15.0};
  id.samples = 4000;
  id.disturbance_values = {1.0};
  return id;
}

TEST(EndToEnd, IdentifyRebuildControlCstr) {
  testing::E2eServer e2e;
  ASSERT_TRUE(e2e.up());
  Connection& historian = *e2e.historian;
  Connection& op = *e2e.op;
  Connection& admin = *e2e.admin;

  // 1. Identification.
  absl::StatusOr<IdentifySummary> ident = IdentifyToHistorian(historian, CstrIdentification());
  ASSERT_TRUE(ident.ok()) << ident.status();
  EXPECT_EQ(ident->segments, 1);
  EXPECT_EQ(ident->samples_sent, 2 * 4001);  // R and T_i at every sample
  EXPECT_EQ(ident->to_us - ident->from_us, int64_t{4000} * 15'000'000);
  EXPECT_EQ(QueryTag(admin, "T_i", 0, 0).points_size(), 4001);

  // 2. The model and its rule set through the admin CLI.
  const std::string spec = absl::StrCat(FMPC_SOURCE_DIR, "/deploy/models/cstr.toml");
  testing::CommandResult created = testing::RunCommand(e2e.Cli("model create --spec " + spec));
  ASSERT_EQ(created.exit_code, 0) << created.output;
  // The paper's model drifts in free run where the ARX baseline does not, so the validation
  // gate refuses it (docs/MODEL.md); the test reproduces the paper's flow, hence --force, and
  // keeps the gate's verdict in its log.
  testing::CommandResult rebuilt = testing::RunCommand(e2e.Cli("rules rebuild cstr --force"));
  ASSERT_EQ(rebuilt.exit_code, 0) << rebuilt.output;
  EXPECT_THAT(rebuilt.output, HasSubstr("validation: "));
  EXPECT_THAT(rebuilt.output, HasSubstr("ARX "));
  std::printf("%s", rebuilt.output.c_str());  // the statistics and the validation table
  {
    auto context = admin.NewContext();
    fmpc::v1::ListRuleSetsRequest request;
    request.set_model("cstr");
    fmpc::v1::ListRuleSetsResponse response;
    ASSERT_TRUE(admin.models().ListRuleSets(context.get(), request, &response).ok());
    ASSERT_EQ(response.active_version(), 1);
    const fmpc::v1::BuildStatistics& stats = response.rule_sets(0).statistics();
    EXPECT_EQ(stats.samples_used(), 2 * 4001);
    EXPECT_EQ(stats.segments(), 1);
    EXPECT_GT(stats.fractal_rule_count(), 0);
    EXPECT_LT(stats.fractal_rule_count(), stats.incremental_rule_count());
    std::printf("rule set v1: |R2| = %lld, |S| = %lld, D = %.3f\n",
                static_cast<long long>(stats.incremental_rule_count()),
                static_cast<long long>(stats.fractal_rule_count()), stats.fractal_dimension());
  }

  // 3. Fig. 7 with the fractal NMPC through the server.
  DcsRunOptions run;
  run.plant = "cstr";
  run.scenario = "fig7";
  run.model = "cstr";
  absl::StatusOr<DcsRunSummary> nmpc = RunThroughServer(historian, op, run);
  ASSERT_TRUE(nmpc.ok()) << nmpc.status();
  std::printf("%s\n", SummaryLine(*nmpc).c_str());
  const int samples = static_cast<int>(nmpc->result.trajectory.t.size());  // N + 1
  ASSERT_TRUE(nmpc->nmpc.has_value());
  EXPECT_EQ(nmpc->nmpc->moves, samples - 1);
  EXPECT_GT(nmpc->start_us, ident->to_us);  // stamped after the identification data
  // Every sample reached the historian on the Ts grid: the pre-roll, then y_k and u_k at t_k.
  const int64_t ts = 15'000'000;
  const fmpc::v1::TagSeries r = QueryTag(admin, "R", nmpc->start_us, nmpc->start_us + samples * ts);
  ASSERT_EQ(r.points_size(), samples);
  for (int k = 0; k < samples; ++k) {
    EXPECT_EQ(r.points(k).timestamp_us(), nmpc->start_us + k * ts);
    EXPECT_EQ(r.points(k).value(), nmpc->result.trajectory.y_measured(0, k)) << "k = " << k;
  }
  const fmpc::v1::TagSeries u =
      QueryTag(admin, "T_i", nmpc->start_us, nmpc->start_us + samples * ts);
  ASSERT_EQ(u.points_size(), samples);
  for (int k = 0; k < samples; ++k) {
    EXPECT_EQ(u.points(k).value(), nmpc->result.trajectory.u(0, k)) << "k = " << k;
  }

  // 4. The best PID (PI and PID, SIMC refined on the scenario's IAE), run in the DCS.
  double best_pid = 1e300;
  std::string best_line;
  for (const char* type : {"pi", "pid"}) {
    DcsRunOptions p = run;
    p.controller = type;
    p.tune = "iae";
    absl::StatusOr<DcsRunSummary> pid = RunThroughServer(historian, op, p);
    ASSERT_TRUE(pid.ok()) << pid.status();
    EXPECT_FALSE(pid->nmpc.has_value());
    EXPECT_EQ(pid->samples_sent, 2 * (21 + samples));  // pre-roll + every sample, R and T_i
    if (pid->result.outputs[0].iae < best_pid) {
      best_pid = pid->result.outputs[0].iae;
      best_line = SummaryLine(*pid);
    }
  }
  std::printf("%s\n", best_line.c_str());
  const double nmpc_iae = nmpc->result.outputs[0].iae;
  std::printf("Fig. 7 through fmpc-server: IAE fractal NMPC %.4f, best PID %.4f (mol/L)s\n",
              nmpc_iae, best_pid);
  EXPECT_LT(nmpc_iae, best_pid);
  EXPECT_GE(nmpc->result.outputs[0].settling_time, 0.0) << "the NMPC did not settle";
}

// The solver's caps that can bind are iteration caps, and the default time cap is far from
// binding, so a loaded machine gives the same moves: the Fig. 7 loop of the paper's model
// (deploy/models/cstr.toml, no time cap of its own) through the server, once alone and once
// with eight busy threads beside it on this machine, the controller reset before each run.
TEST(ClosedLoop, SameMovesAtLoad1AndLoad8) {
  testing::E2eServer e2e;
  ASSERT_TRUE(e2e.up());
  ASSERT_TRUE(IdentifyToHistorian(*e2e.historian, CstrIdentification()).ok());
  const std::string spec = absl::StrCat(FMPC_SOURCE_DIR, "/deploy/models/cstr.toml");
  ASSERT_EQ(testing::RunCommand(e2e.Cli("model create --spec " + spec)).exit_code, 0);
  ASSERT_EQ(testing::RunCommand(e2e.Cli("rules rebuild cstr --force")).exit_code, 0);

  DcsRunOptions run;

  run.plant = "cstr";

  run.scenario = "fig7";

  run.model = "cstr";
  run.deadline = std::chrono::milliseconds(60000);  // the call's deadline must not bind either
  auto reset_and_run = [&]() -> absl::StatusOr<DcsRunSummary> {
    auto context = e2e.op->NewContext();
    fmpc::v1::ResetControllerRequest request;
    request.set_model("cstr");
    fmpc::v1::ResetControllerResponse response;
    const grpc::Status s = e2e.op->control().ResetController(context.get(), request, &response);
    if (!s.ok()) return absl::InternalError(s.error_message());
    return RunThroughServer(*e2e.historian, *e2e.op, run);
  };
  absl::StatusOr<DcsRunSummary> alone = reset_and_run();
  ASSERT_TRUE(alone.ok()) << alone.status();

  std::atomic<bool> stop{false};
  std::vector<std::thread> load;
  for (int i = 0; i < 8; ++i) {
    load.emplace_back([&stop] {
      volatile double x = 1.0;
      while (!stop.load(std::memory_order_relaxed)) x = x * 1.0000001 + 1e-9;
    });
  }
  absl::StatusOr<DcsRunSummary> loaded = reset_and_run();
  stop = true;
  for (std::thread& t : load) t.join();
  ASSERT_TRUE(loaded.ok()) << loaded.status();

  std::printf("alone:  %s\nloaded: %s\n", SummaryLine(*alone).c_str(),
              SummaryLine(*loaded).c_str());
  const Eigen::MatrixXd& u0 = alone->result.trajectory.u;
  const Eigen::MatrixXd& u8 = loaded->result.trajectory.u;
  ASSERT_EQ(u0.cols(), u8.cols());
  ASSERT_GT(u0.cols(), 50);
  for (Eigen::Index k = 0; k < u0.cols(); ++k) {
    ASSERT_EQ(u0(0, k), u8(0, k)) << "sample " << k;
  }
  ASSERT_TRUE(alone->nmpc.has_value() && loaded->nmpc.has_value());
  EXPECT_EQ(alone->nmpc->fallbacks(), loaded->nmpc->fallbacks());
}

}  // namespace
}  // namespace fmpc
