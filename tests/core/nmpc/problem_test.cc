#include "core/nmpc/problem.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>

#include "core/nmpc/nmpc.h"
#include "testing/nmpc_test_models.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

void ExpectInvalid(const absl::Status& s, const std::string& field) {
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(std::string(s.message()), HasSubstr(field));
}

TEST(NmpcOptions, DefaultsAreValid) { EXPECT_TRUE(NmpcOptions().Validate(2, 2).ok()); }

TEST(NmpcOptions, RejectsZeroHorizon) {
  NmpcOptions o;
  o.horizon = 0;
  const absl::Status s = o.Validate(1, 1);
  ExpectInvalid(s, "horizon");
  EXPECT_EQ(s.message(), "horizon: must be in [1, 200], got 0");
}

// The default options changed by `edit` fail Validate(ny, nu) with INVALID_ARGUMENT naming
// `field`.
void ExpectInvalidEdit(int ny, int nu, const std::string& field,
                       const std::function<void(NmpcOptions&)>& edit) {
  NmpcOptions o;
  edit(o);
  ExpectInvalid(o.Validate(ny, nu), field);
}

TEST(NmpcOptions, RejectsHugeHorizon) {
  ExpectInvalidEdit(1, 1, "horizon: must be in [1, 200], got 1000000",
                    [](NmpcOptions& o) { o.horizon = 1000000; });
}

TEST(NmpcOptions, RejectsControlHorizonBeyondHorizon) {
  ExpectInvalidEdit(1, 1, "control_horizon: must be in [1, 5], got 6", [](NmpcOptions& o) {
    o.horizon = 5;
    o.control_horizon = 6;
  });
}

TEST(NmpcOptions, RejectsNanWeights) {
  ExpectInvalidEdit(2, 1, "output_weight[1]",
                    [](NmpcOptions& o) { o.output_weight = Eigen::Vector2d(1.0, std::nan("")); });
  ExpectInvalidEdit(2, 1, "move_weight[0]",
                    [](NmpcOptions& o) { o.move_weight = Eigen::VectorXd::Constant(1, -1.0); });
  ExpectInvalidEdit(2, 1, "soft_limits.quadratic_weight[0]", [](NmpcOptions& o) {
    o.soft_limits.quadratic_weight = Eigen::Vector2d(std::nan(""), 1.0);
  });
}

TEST(NmpcOptions, RejectsWrongSizes) {
  ExpectInvalidEdit(2, 1, "output_weight: must have 2 elements",
                    [](NmpcOptions& o) { o.output_weight = Eigen::VectorXd::Ones(3); });
  ExpectInvalidEdit(2, 1, "u_min: must have 1 elements",
                    [](NmpcOptions& o) { o.u_min = Eigen::VectorXd::Zero(2); });
  ExpectInvalidEdit(2, 2, "du_max", [](NmpcOptions& o) { o.du_max = Eigen::VectorXd::Ones(3); });
}

TEST(NmpcOptions, RejectsInvertedBounds) {
  ExpectInvalidEdit(1, 2, "u_min[1]: must be <= u_max[1]", [](NmpcOptions& o) {
    o.u_min = Eigen::Vector2d(0.0, 1.0);
    o.u_max = Eigen::Vector2d(1.0, 0.5);
  });
  ExpectInvalidEdit(1, 1, "soft_limits.y_min[0]", [](NmpcOptions& o) {
    o.soft_limits.y_min = Eigen::VectorXd::Constant(1, 2.0);
    o.soft_limits.y_max = Eigen::VectorXd::Constant(1, 1.0);
  });
}

TEST(NmpcOptions, RejectsNonPositiveRateLimitAndSolverSettings) {
  ExpectInvalidEdit(1, 1, "du_max[0]", [](NmpcOptions& o) { o.du_max = Eigen::VectorXd::Zero(1); });
  ExpectInvalidEdit(1, 1, "time_budget_s", [](NmpcOptions& o) { o.time_budget_s = 0.0; });
  ExpectInvalidEdit(1, 1, "max_iterations", [](NmpcOptions& o) { o.max_iterations = 0; });
  ExpectInvalidEdit(1, 1, "tolerance", [](NmpcOptions& o) { o.tolerance = std::nan(""); });
}

TEST(Nmpc, CreateRejectsBadOptions) {
  const LinearPredictor p = testing::SisoArx();
  NmpcOptions o;
  o.horizon = 0;
  ExpectInvalid(Nmpc::Create(&p, o).status(), "horizon");
  ExpectInvalid(Nmpc::Create(nullptr, NmpcOptions()).status(), "predictor");
}

TEST(Nmpc, OptimizeMoveRejectsMalformedRequest) {
  const LinearPredictor p = testing::SisoArx();
  auto nmpc = Nmpc::Create(&p, NmpcOptions());
  ASSERT_TRUE(nmpc.ok());
  NmpcRequest good;
  good.history.y = Eigen::RowVector2d(0.0, 0.0);
  good.history.u = Eigen::MatrixXd::Zero(1, 1);
  good.setpoint = Eigen::MatrixXd::Ones(1, 1);
  ASSERT_TRUE((*nmpc)->OptimizeMove(good).ok());

  NmpcRequest r = good;
  r.setpoint = Eigen::MatrixXd::Ones(1, 3);
  ExpectInvalid((*nmpc)->OptimizeMove(r).status(), "setpoint");
  r = good;
  r.history.y(0, 1) = std::nan("");
  ExpectInvalid((*nmpc)->OptimizeMove(r).status(), "history.y");
  r = good;
  r.history.y = Eigen::MatrixXd::Zero(2, 2);
  ExpectInvalid((*nmpc)->OptimizeMove(r).status(), "history.y");
  r = good;
  r.last_input = Eigen::VectorXd::Zero(2);
  ExpectInvalid((*nmpc)->OptimizeMove(r).status(), "last_input");
  r = good;
  r.history.u.resize(1, 0);
  ExpectInvalid((*nmpc)->OptimizeMove(r).status(), "last_input");
}

// The SISO ARX at rest at y = 0 with the last input `last_u`, toward a zero set-point.
NmpcRequest AtRestRequest(double last_u) {
  NmpcRequest r;
  r.history.y = Eigen::RowVector2d(0.0, 0.0);
  r.history.u = Eigen::MatrixXd::Constant(1, 1, last_u);
  r.setpoint = Eigen::MatrixXd::Zero(1, 1);
  return r;
}

// N0 = Nc = 4 with u in [0, 1] and |Δu| <= 0.2.
NmpcOptions BoundedFourStepOptions() {
  NmpcOptions o;
  o.horizon = 4;
  o.control_horizon = 4;
  o.u_min = Eigen::VectorXd::Constant(1, 0.0);
  o.u_max = Eigen::VectorXd::Constant(1, 1.0);
  o.du_max = Eigen::VectorXd::Constant(1, 0.2);
  return o;
}

TEST(MoveProblem, PlanHoldsInputsAfterControlHorizon) {
  const LinearPredictor p = testing::SisoArx();
  NmpcOptions o;
  o.horizon = 5;
  o.control_horizon = 2;
  auto problem = MoveProblem::Create(p, o, AtRestRequest(1.0), Eigen::VectorXd());
  ASSERT_TRUE(problem.ok());
  const Eigen::MatrixXd plan = problem->Plan(Eigen::Vector2d(0.5, -0.25));
  EXPECT_EQ(plan, (Eigen::MatrixXd(1, 5) << 1.5, 1.25, 1.25, 1.25, 1.25).finished());
  EXPECT_EQ(problem->MovesFromPlan(plan), Eigen::Vector2d(0.5, -0.25));
}

TEST(MoveProblem, ProjectLandsInsideBoundsAndRates) {
  const LinearPredictor p = testing::SisoArx();
  auto problem =
      MoveProblem::Create(p, BoundedFourStepOptions(), AtRestRequest(0.9), Eigen::VectorXd());
  ASSERT_TRUE(problem.ok());
  const Eigen::VectorXd x(Eigen::Vector4d(0.5, -3.0, std::nan(""), 0.1));
  EXPECT_FALSE(problem->IsHardFeasible(x, 1e-9));
  const Eigen::VectorXd projected = problem->Project(x);
  EXPECT_TRUE(problem->IsHardFeasible(projected, 1e-12));
  const Eigen::MatrixXd expected = (Eigen::MatrixXd(1, 4) << 1.0, 0.8, 0.8, 0.9).finished();
  EXPECT_LE((problem->Plan(projected) - expected).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(MoveProblem, UnreachableBoundsAreWidenedToAFullRateRamp) {
  const LinearPredictor p = testing::SisoArx();
  // An operator left the input at 1.5, above u_max.
  auto problem =
      MoveProblem::Create(p, BoundedFourStepOptions(), AtRestRequest(1.5), Eigen::VectorXd());
  ASSERT_TRUE(problem.ok());
  Eigen::VectorXd x_lo, x_hi, g_lo, g_hi;
  problem->Bounds(&x_lo, &x_hi, &g_lo, &g_hi);
  EXPECT_NEAR(g_hi[0], 1.3, 1e-12);
  EXPECT_NEAR(g_hi[1], 1.1, 1e-12);
  EXPECT_NEAR(g_hi[2], 1.0, 1e-12);
  EXPECT_NEAR(g_hi[3], 1.0, 1e-12);
}

}  // namespace
}  // namespace fmpc
