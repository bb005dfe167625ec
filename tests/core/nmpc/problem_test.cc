#include "core/nmpc/problem.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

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

TEST(NmpcOptions, RejectsHugeHorizon) {
  NmpcOptions o;
  o.horizon = 1000000;
  ExpectInvalid(o.Validate(1, 1), "horizon: must be in [1, 200], got 1000000");
}

TEST(NmpcOptions, RejectsControlHorizonBeyondHorizon) {
  NmpcOptions o;
  o.horizon = 5;
  o.control_horizon = 6;
  ExpectInvalid(o.Validate(1, 1), "control_horizon: must be in [1, 5], got 6");
}

TEST(NmpcOptions, RejectsNanWeights) {
  NmpcOptions o;
  o.output_weight = Eigen::Vector2d(1.0, std::nan(""));
  ExpectInvalid(o.Validate(2, 1), "output_weight[1]");
  NmpcOptions r;
  r.move_weight = Eigen::VectorXd::Constant(1, -1.0);
  ExpectInvalid(r.Validate(2, 1), "move_weight[0]");
  NmpcOptions s;
  s.soft_limits.quadratic_weight = Eigen::Vector2d(std::nan(""), 1.0);
  ExpectInvalid(s.Validate(2, 1), "soft_limits.quadratic_weight[0]");
}

TEST(NmpcOptions, RejectsWrongSizes) {
  NmpcOptions o;
  o.output_weight = Eigen::VectorXd::Ones(3);
  ExpectInvalid(o.Validate(2, 1), "output_weight: must have 2 elements");
  NmpcOptions u;
  u.u_min = Eigen::VectorXd::Zero(2);
  ExpectInvalid(u.Validate(2, 1), "u_min: must have 1 elements");
  NmpcOptions d;
  d.du_max = Eigen::VectorXd::Ones(3);
  ExpectInvalid(d.Validate(2, 2), "du_max");
}

TEST(NmpcOptions, RejectsInvertedBounds) {
  NmpcOptions o;
  o.u_min = Eigen::Vector2d(0.0, 1.0);
  o.u_max = Eigen::Vector2d(1.0, 0.5);
  ExpectInvalid(o.Validate(1, 2), "u_min[1]: must be <= u_max[1]");
  NmpcOptions y;
  y.soft_limits.y_min = Eigen::VectorXd::Constant(1, 2.0);
  y.soft_limits.y_max = Eigen::VectorXd::Constant(1, 1.0);
  ExpectInvalid(y.Validate(1, 1), "soft_limits.y_min[0]");
}

TEST(NmpcOptions, RejectsNonPositiveRateLimitAndSolverSettings) {
  NmpcOptions o;
  o.du_max = Eigen::VectorXd::Zero(1);
  ExpectInvalid(o.Validate(1, 1), "du_max[0]");
  NmpcOptions t;
  t.time_budget_s = 0.0;
  ExpectInvalid(t.Validate(1, 1), "time_budget_s");
  NmpcOptions i;
  i.max_iterations = 0;
  ExpectInvalid(i.Validate(1, 1), "max_iterations");
  NmpcOptions tol;
  tol.tolerance = std::nan("");
  ExpectInvalid(tol.Validate(1, 1), "tolerance");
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
