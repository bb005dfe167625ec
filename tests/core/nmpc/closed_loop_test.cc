// The fallback ladder under forced failures.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <string>

#include "core/nmpc/nmpc.h"
#include "testing/nmpc_test_models.h"

namespace fmpc {
namespace {

using ::fmpc::testing::FailingPredictor;
using ::fmpc::testing::SimulatedPlant;
using ::fmpc::testing::TwoByTwoArx;
using ::testing::HasSubstr;

NmpcOptions TightOptions() {
  NmpcOptions o;
  o.horizon = 6;
  o.control_horizon = 3;
  o.move_weight = Eigen::Vector2d(0.01, 0.01);
  o.u_min = Eigen::Vector2d(-0.3, -0.5);
  o.u_max = Eigen::Vector2d(0.5, 0.4);
  o.du_max = Eigen::Vector2d(0.05, 0.1);
  return o;
}

// The 2×2 plant at y = 0 with inputs 0.1 inside TightOptions' bounds, stepped to (1, -1).
NmpcRequest StepFromRest() {
  NmpcRequest request;
  request.history.y = Eigen::Vector2d::Zero();
  request.history.u = Eigen::Vector2d(0.1, 0.1);
  request.setpoint = Eigen::Vector2d(1.0, -1.0);
  return request;
}

void ExpectFeasibleMove(const NmpcOptions& o, const Eigen::VectorXd& u_prev, const NmpcResult& r,
                        int step) {
  ASSERT_EQ(r.move.size(), 2) << "step " << step;
  ASSERT_TRUE(r.move.allFinite()) << "step " << step;
  for (int i = 0; i < 2; ++i) {
    EXPECT_GE(r.move[i], o.u_min[i] - 1e-12) << "step " << step;
    EXPECT_LE(r.move[i], o.u_max[i] + 1e-12) << "step " << step;
    EXPECT_LE(std::abs(r.move[i] - u_prev[i]), o.du_max[i] + 1e-12) << "step " << step;
  }
  EXPECT_EQ(r.move, r.plan.col(0));
}

TEST(ClosedLoop, FallbackAlwaysReturnsMove) {
  const LinearPredictor model = TwoByTwoArx();
  FailingPredictor predictor(&model);
  const NmpcOptions options = TightOptions();
  auto nmpc = Nmpc::Create(&predictor, options);
  ASSERT_TRUE(nmpc.ok());
  SimulatedPlant plant(&model, Eigen::Vector2d::Zero(), Eigen::Vector2d(0.1, 0.1));
  const Eigen::Vector2d ys(1.0, -1.0);

  auto step = [&](int k) {
    NmpcRequest request;
    request.history = plant.history();
    request.setpoint = ys;
    absl::StatusOr<NmpcResult> r = (*nmpc)->OptimizeMove(request);
    EXPECT_TRUE(r.ok()) << r.status();
    if (!r.ok()) return NmpcResult();
    ExpectFeasibleMove(options, plant.last_input(), *r, k);
    plant.Apply(r->move, Eigen::Vector2d::Zero());
    return *r;
  };

  // Healthy: the full solve answers.
  for (int k = 0; k < 4; ++k) EXPECT_EQ(step(k).rung, Rung::kFullSolve);

  // NaN predictions: both solves fail, the last plan is replayed N0−1 times, then the input
  // is held.
  predictor.set_mode(FailingPredictor::Mode::kNan);
  for (int k = 0; k < options.horizon - 1; ++k) {
    const NmpcResult r = step(10 + k);
    EXPECT_EQ(r.rung, Rung::kShiftedPlan);
    EXPECT_EQ(r.full_solve.termination, SolveTermination::kFailed);
    EXPECT_EQ(r.relaxed_solve.termination, SolveTermination::kFailed);
    EXPECT_THAT(r.fallback_reason, HasSubstr("full_solve: failed"));
    EXPECT_THAT(r.fallback_reason, HasSubstr("non-finite"));
  }
  const Eigen::VectorXd held = plant.last_input();
  NmpcResult r = step(20);
  EXPECT_EQ(r.rung, Rung::kHoldLastInput);
  EXPECT_EQ(r.move, held);

  // An error status from the predictor: the reason is kept.
  predictor.set_mode(FailingPredictor::Mode::kError);
  r = step(21);
  EXPECT_EQ(r.rung, Rung::kHoldLastInput);
  EXPECT_THAT(r.fallback_reason, HasSubstr("injected predictor failure"));
  EXPECT_TRUE(r.prediction.size() == 0);

  // Recovery.
  predictor.set_mode(FailingPredictor::Mode::kHealthy);
  EXPECT_EQ(step(22).rung, Rung::kFullSolve);
}

TEST(ClosedLoop, FirstCallFailureHoldsInputInsideBounds) {
  const LinearPredictor model = TwoByTwoArx();
  FailingPredictor predictor(&model);
  predictor.set_mode(FailingPredictor::Mode::kError);
  const NmpcOptions options = TightOptions();
  auto nmpc = Nmpc::Create(&predictor, options);
  ASSERT_TRUE(nmpc.ok());
  NmpcRequest request;
  request.history.y = Eigen::Vector2d::Zero();
  request.history.u = Eigen::Vector2d(0.52, -0.2);  // u_max[0] = 0.5: outside by < one rate step
  request.setpoint = Eigen::Vector2d(1.0, 1.0);
  absl::StatusOr<NmpcResult> r = (*nmpc)->OptimizeMove(request);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->rung, Rung::kHoldLastInput);
  ExpectFeasibleMove(options, request.history.u.col(0), *r, 0);
  EXPECT_DOUBLE_EQ(r->move[0], 0.5);
  EXPECT_DOUBLE_EQ(r->move[1], -0.2);
}

TEST(ClosedLoop, ExpiredDeadlineStillReturnsFeasibleMove) {
  const LinearPredictor model = TwoByTwoArx();
  const NmpcOptions options = TightOptions();
  auto nmpc = Nmpc::Create(&model, options);
  ASSERT_TRUE(nmpc.ok());
  NmpcRequest request = StepFromRest();
  request.deadline = std::chrono::steady_clock::now() - std::chrono::seconds(1);
  absl::StatusOr<NmpcResult> r = (*nmpc)->OptimizeMove(request);
  ASSERT_TRUE(r.ok());
  ExpectFeasibleMove(options, request.history.u.col(0), *r, 0);
  // The solve stopped at once on the time cap; its starting point is feasible and usable.
  EXPECT_EQ(r->full_solve.termination, SolveTermination::kTimeLimit) << r->full_solve.message;
  EXPECT_EQ(r->rung, Rung::kFullSolve);
  EXPECT_LE(r->full_solve.iterations, 1);
}

TEST(ClosedLoop, IterationCapIsReportedAndUsable) {
  const LinearPredictor model = TwoByTwoArx();
  NmpcOptions options = TightOptions();
  options.max_iterations = 2;
  auto nmpc = Nmpc::Create(&model, options);
  ASSERT_TRUE(nmpc.ok());
  NmpcRequest request = StepFromRest();
  absl::StatusOr<NmpcResult> r = (*nmpc)->OptimizeMove(request);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->full_solve.termination, SolveTermination::kIterationLimit) << r->full_solve.message;
  EXPECT_EQ(r->rung, Rung::kFullSolve);
  EXPECT_LE(r->full_solve.iterations, 2);
  ExpectFeasibleMove(options, request.history.u.col(0), *r, 0);
}

}  // namespace
}  // namespace fmpc
