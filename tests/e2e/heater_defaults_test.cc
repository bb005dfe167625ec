// A plant of the user's own, tried as a new user would: the FOPDT heater (gain 0.8 degC per %,
// time constant 120 s, dead time 30 s, Ts 10 s, 2 % measurement noise) identified from a
// random-step run, its model created from tags, ranges and Ts only with the `fmpc` CLI and
// rebuilt with every server default. Its predictions stay inside the range or are flagged, its
// moves respect the default rate limit, and in closed loop it controls at least as well as a
// PI tuned on the scenario, for the scenario's identification run and for three others.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>

#include "absl/strings/str_cat.h"
#include "fmpc/v1/control.pb.h"
#include "fmpc/v1/historian.pb.h"
#include "fmpc/v1/models.pb.h"
#include "plants/dcs/dcs_session.h"
#include "tests/e2e/e2e_server.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

constexpr double kLo = 20.0, kHi = 100.0;  // TI-201, degC
constexpr double kOpSpan = 100.0;          // HIC-201.OP, %

// Identifies the heater into `e2e`'s historian (APRBS seed `seed`, 0 = the scenario's) and
// creates and rebuilds model "heater" from what a user knows of it, nothing else: tags, ranges
// and Ts, every other choice the server's default.
void HeaterModelFromDefaults(testing::E2eServer& e2e, uint64_t seed) {
  IdentifyOptions id;
  id.plant = "heater";
  id.seed = seed;
  absl::StatusOr<IdentifySummary> ident = IdentifyToHistorian(*e2e.historian, id);
  ASSERT_TRUE(ident.ok()) << ident.status();
  testing::CommandResult created =
      testing::RunCommand(e2e.Cli("model create --name heater --output TI-201:20:100:degC "
                                  "--input HIC-201.OP:0:100:% --ts 10"));
  ASSERT_EQ(created.exit_code, 0) << created.output;
  EXPECT_THAT(created.output, HasSubstr("orders chosen from"));
  std::printf("%s", created.output.c_str());
  testing::CommandResult rebuilt = testing::RunCommand(e2e.Cli("rules rebuild heater"));
  ASSERT_EQ(rebuilt.exit_code, 0) << rebuilt.output;
  EXPECT_THAT(rebuilt.output, HasSubstr("gate: passed"));
  std::printf("%s", rebuilt.output.c_str());
}

// IAE of the NMPC on `e2e`'s model "heater" and of a PI tuned on the scenario's IAE, both on
// heater_setpoint through the server.
struct HeaterIae {
  double nmpc = 0.0;
  double pi = 0.0;
};
absl::StatusOr<HeaterIae> HeaterSetpointIae(testing::E2eServer& e2e) {
  DcsRunOptions run;
  run.plant = "heater";
  run.scenario = "heater_setpoint";
  run.model = "heater";
  absl::StatusOr<DcsRunSummary> nmpc = RunThroughServer(*e2e.historian, *e2e.op, run);
  if (!nmpc.ok()) return nmpc.status();
  std::printf("%s\n", SummaryLine(*nmpc).c_str());
  DcsRunOptions pi = run;
  pi.controller = "pi";
  pi.tune = "iae";
  absl::StatusOr<DcsRunSummary> baseline = RunThroughServer(*e2e.historian, *e2e.op, pi);
  if (!baseline.ok()) return baseline.status();
  std::printf("%s\n", SummaryLine(*baseline).c_str());
  HeaterIae iae{nmpc->result.outputs[0].iae, baseline->result.outputs[0].iae};
  std::printf(
      "heater_setpoint through fmpc-server, defaults: IAE NMPC %.1f, tuned PI %.1f degC s\n",
      iae.nmpc, iae.pi);
  return iae;
}

TEST(Safety, HeaterDefaultsAreSafe) {
  testing::E2eServer e2e;
  ASSERT_TRUE(e2e.up());
  ASSERT_NO_FATAL_FAILURE(HeaterModelFromDefaults(e2e, 0));
  const Connection& op = *e2e.op;

  // 1. OP = 70 % for 30 samples from the newest window: inside the range, or flagged.
  {
    fmpc::v1::PredictRequest request = testing::PredictRequestOf("heater", 30, "HIC-201.OP", 70.0);
    fmpc::v1::PredictResponse response;
    const grpc::Status s =
        CallUnary(op, op.control(), &fmpc::v1::Control::Stub::Predict, request, &response);
    ASSERT_TRUE(s.ok()) << s.error_message();
    ASSERT_EQ(response.predicted_outputs_size(), 1);
    bool outside = false;
    for (double y : response.predicted_outputs(0).values()) {
      outside = outside || !std::isfinite(y) || y < kLo - 8.0 || y > kHi + 8.0;
    }
    if (outside) {
      EXPECT_TRUE(response.extrapolated());
      EXPECT_GT(response.out_of_range_steps(), 0);
    }
    // The heater settles at 20 + 0.8 · 70 = 76 degC; after 30 samples (2.5 time constants past
    // the dead time) it is most of the way there.
    const double last = response.predicted_outputs(0).values(29);
    EXPECT_GT(last, 60.0);
    EXPECT_LT(last, 85.0);
  }

  // 2. One move to 60 degC: within the default rate limit of 10 % of the input span.
  {
    fmpc::v1::OptimizeMoveRequest request = testing::MoveRequestOf("heater", "TI-201", 60.0);
    fmpc::v1::OptimizeMoveResponse response;
    const grpc::Status s =
        CallUnary(op, op.control(), &fmpc::v1::Control::Stub::OptimizeMove, request, &response);
    ASSERT_TRUE(s.ok()) << s.error_message();
    ASSERT_EQ(response.move_size(), 1);
    ASSERT_EQ(response.plan_size(), 1);
    // u_{k−1}: the newest OP in the historian, the window's last input.
    fmpc::v1::QueryRequest query;
    query.add_tags("HIC-201.OP");
    query.set_order(fmpc::v1::QUERY_ORDER_DESCENDING);
    query.set_limit(1);
    fmpc::v1::QueryResponse newest;
    ASSERT_TRUE(CallUnary(*e2e.admin, e2e.admin->historian(), &fmpc::v1::Historian::Stub::Query,
                          query, &newest)
                    .ok());
    ASSERT_EQ(newest.series(0).points_size(), 1);
    const double u_prev = newest.series(0).points(0).value();
    EXPECT_LE(std::abs(response.move(0).value() - u_prev), 0.1 * kOpSpan + 1e-9);
    // The estimate the move was based on is returned (zero at the first call of a loop).
    ASSERT_EQ(response.estimated_disturbance_size(), 1);
    EXPECT_EQ(response.estimated_disturbance(0).tag(), "TI-201");
    EXPECT_TRUE(std::isfinite(response.estimated_disturbance(0).value()));
    EXPECT_GE(response.move(0).value(), 0.0);
    EXPECT_LE(response.move(0).value(), kOpSpan);
  }

  // 3. In closed loop: set point 50 -> 60 degC, then the ambient 20 -> 25 degC.
  absl::StatusOr<HeaterIae> iae = HeaterSetpointIae(e2e);
  ASSERT_TRUE(iae.ok()) << iae.status();
  EXPECT_LE(iae->nmpc, iae->pi);
}

// The same untuned claim on other identification runs of the same design (APRBS seeds other
// than the scenario's): the win must not rest on one lucky data set.
TEST(ClosedLoop, DefaultsBeatPiOnHeater) {
  for (const uint64_t seed : {25u, 26u, 27u}) {
    SCOPED_TRACE(absl::StrCat("APRBS seed ", seed));
    testing::E2eServer e2e;
    ASSERT_TRUE(e2e.up());
    ASSERT_NO_FATAL_FAILURE(HeaterModelFromDefaults(e2e, seed));
    absl::StatusOr<HeaterIae> iae = HeaterSetpointIae(e2e);
    ASSERT_TRUE(iae.ok()) << iae.status();
    EXPECT_LE(iae->nmpc, iae->pi);
  }
}

}  // namespace
}  // namespace fmpc
