// The physical-model predictor: CVODES predictions and forward-sensitivity Jacobian against the
// plant simulator and central differences, the state it keeps, eq. 5's identification, and the
// NMPC objective gradient through it.
#include "plants/physical_model_predictor.h"

#include <cmath>
#include <memory>

#include "core/nmpc/problem.h"
#include "gtest/gtest.h"
#include "plants/cstr.h"
#include "plants/plant.h"

namespace fmpc {
namespace {

constexpr double kTs = 15.0;

// max |a − b| / max |b|: the relative error of a whole matrix.
double RelativeError(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / b.cwiseAbs().maxCoeff();
}

History OneSample(double y, double u_prev) {
  History h;
  h.y = Eigen::MatrixXd::Constant(1, 1, y);
  h.u = Eigen::MatrixXd::Constant(1, 1, u_prev);
  return h;
}

std::unique_ptr<PhysicalModelPredictor> MakeCstrPredictor(double a_i, double rtol,
                                                          bool sens_error_control = false) {
  PhysicalModelPredictorOptions o;
  o.sensitivity_error_control = sens_error_control;
  o.sample_period = kTs;
  o.disturbance = Eigen::VectorXd::Constant(1, a_i);
  o.rtol = rtol;
  o.atol_fraction = rtol * 1e-2;
  absl::StatusOr<std::unique_ptr<PhysicalModelPredictor>> p =
      PhysicalModelPredictor::Create(std::make_unique<CstrModel>(), o);
  EXPECT_TRUE(p.ok()) << p.status();
  return std::move(*p);
}

// A plan that visits both sides of the gain's sign change region and moves every sample.
Eigen::MatrixXd TestPlan(int steps) {
  Eigen::MatrixXd plan(1, steps);
  for (int j = 0; j < steps; ++j) plan(0, j) = 427.0 + 8.0 * std::sin(0.7 * j) - 0.5 * j;
  return plan;
}

TEST(PhysicalModelPredictor, PredictionsMatchThePlantSimulatedWithTheSameInputs) {
  std::unique_ptr<PhysicalModelPredictor> p = MakeCstrPredictor(1.0, 1e-9);
  ASSERT_TRUE(p->Observe(OneSample(0.5051, 427.0)).ok());  // starts at the steady state
  PlantOptions po;
  po.rtol = 1e-10;
  po.atol_fraction = 1e-12;
  absl::StatusOr<std::unique_ptr<Plant>> plant = Plant::Create(std::make_unique<CstrModel>(), po);
  ASSERT_TRUE(plant.ok());
  const Eigen::VectorXd d = Eigen::VectorXd::Constant(1, 1.0);
  ASSERT_TRUE((*plant)->InitializeAtSteadyState(Eigen::VectorXd::Constant(1, 427.0), d).ok());
  EXPECT_LT((p->state() - (*plant)->state()).cwiseAbs().maxCoeff(), 1e-8);

  const Eigen::MatrixXd plan = TestPlan(12);
  Eigen::MatrixXd pred;
  PredictionQuality q;
  ASSERT_TRUE(p->Predict(OneSample(0.5051, 427.0), plan, &pred, nullptr, &q).ok());
  ASSERT_EQ(pred.rows(), 1);
  ASSERT_EQ(pred.cols(), 12);
  for (int j = 0; j < 12; ++j) {
    ASSERT_TRUE((*plant)->Step(plan.col(j), d, kTs).ok());
    EXPECT_NEAR(pred(0, j), (*plant)->TrueOutputs()[0], 2e-7) << "step " << j;
  }
  EXPECT_EQ(q.coverage.size(), 12);
  EXPECT_DOUBLE_EQ(q.coverage.minCoeff(), 1.0);
  EXPECT_EQ(q.extrapolated_steps, 0);
}

TEST(PhysicalModelPredictor, JacobianMatchesCentralDifferences) {
  // The Jacobian from sensitivities under CVODES' error test at rtol 1e-9; the differences
  // from a separate, tighter (1e-12) state-only integration so that their noise (~rtol/step)
  // stays far below the tolerance.
  std::unique_ptr<PhysicalModelPredictor> p = MakeCstrPredictor(1.05, 1e-9, true);
  std::unique_ptr<PhysicalModelPredictor> p_fd = MakeCstrPredictor(1.05, 1e-12);
  const History h = OneSample(0.53, 420.0);
  ASSERT_TRUE(p->Observe(h).ok());
  ASSERT_TRUE(p_fd->Observe(h).ok());
  const Eigen::MatrixXd plan = TestPlan(10);
  Eigen::MatrixXd pred, jac;
  const absl::Status st = p->Predict(h, plan, &pred, &jac, nullptr);
  ASSERT_TRUE(st.ok()) << st;
  ASSERT_EQ(jac.rows(), 10);
  ASSERT_EQ(jac.cols(), 10);
  Eigen::MatrixXd fd(10, 10);
  const double step = 0.05;  // K: truncation ~(h/10 K)², integration noise ~rtol/h, both < 1e-6
  for (int l = 0; l < 10; ++l) {
    Eigen::MatrixXd up = plan, um = plan, yp, ym;
    up(0, l) += step;
    um(0, l) -= step;
    ASSERT_TRUE(p_fd->Predict(h, up, &yp, nullptr, nullptr).ok());
    ASSERT_TRUE(p_fd->Predict(h, um, &ym, nullptr, nullptr).ok());
    fd.col(l) = (yp - ym).transpose() / (2.0 * step);
  }
  EXPECT_LE(RelativeError(jac, fd), 1e-5) << "jac\n" << jac << "\nfd\n" << fd;
  // Causality: ŷ_{k+1+i} does not depend on u_{k+j} for j > i.
  for (int i = 0; i < 10; ++i) {
    for (int j = i + 1; j < 10; ++j) EXPECT_EQ(jac(i, j), 0.0);
  }
  // The predictions with and without the Jacobian agree (to the integration tolerance).
  Eigen::MatrixXd pred2;
  ASSERT_TRUE(p->Predict(h, plan, &pred2, nullptr, nullptr).ok());
  EXPECT_LT((pred - pred2).cwiseAbs().maxCoeff(), 1e-7);  // different steps, same rtol
}

TEST(PhysicalModelPredictor, ObserveAdvancesTheStateAndPredictKnowsThePreviousHistory) {
  std::unique_ptr<PhysicalModelPredictor> p = MakeCstrPredictor(1.0, 1e-9);
  const History h0 = OneSample(0.5051, 427.0);
  ASSERT_TRUE(p->Observe(h0).ok());
  const Eigen::VectorXd x0 = p->state();
  const History h1 = OneSample(0.5060, 420.0);  // u_k = 420 was applied over the last sample
  ASSERT_TRUE(p->Observe(h1).ok());
  EXPECT_GT((p->state() - x0).norm(), 1e-4);
  // From the previous history: starts at x̂_{k−1}, so u = 420 reproduces x̂_k's output.
  Eigen::MatrixXd from_prev, from_now;
  ASSERT_TRUE(
      p->Predict(h0, Eigen::MatrixXd::Constant(1, 1, 420.0), &from_prev, nullptr, nullptr).ok());
  EXPECT_NEAR(from_prev(0, 0), p->state()[1], 1e-9);  // y = R = x[1]
  ASSERT_TRUE(
      p->Predict(h1, Eigen::MatrixXd::Constant(1, 1, 420.0), &from_now, nullptr, nullptr).ok());
  EXPECT_GT(std::abs(from_now(0, 0) - from_prev(0, 0)), 1e-5);
  p->ResetState();
  EXPECT_EQ(
      p->Predict(h1, Eigen::MatrixXd::Constant(1, 1, 420.0), &from_now, nullptr, nullptr).code(),
      absl::StatusCode::kFailedPrecondition);
}

TEST(PhysicalModelPredictor, OnlineIdentificationRecoversTheDisturbance) {
  PhysicalModelPredictorOptions o;
  o.sample_period = kTs;
  o.disturbance = Eigen::VectorXd::Constant(1, 1.0);  // wrong: the plant runs at 1.05
  o.identify = OnlineIdentificationOptions{0, 8, 0.8, 1.2, 5};
  absl::StatusOr<std::unique_ptr<PhysicalModelPredictor>> p =
      PhysicalModelPredictor::Create(std::make_unique<CstrModel>(), o);
  ASSERT_TRUE(p.ok()) << p.status();
  absl::StatusOr<std::unique_ptr<Plant>> plant = Plant::Create(std::make_unique<CstrModel>());
  ASSERT_TRUE(plant.ok());
  Eigen::VectorXd u = Eigen::VectorXd::Constant(1, 427.0);
  ASSERT_TRUE((*plant)->InitializeAtSteadyState(u, Eigen::VectorXd::Constant(1, 1.0)).ok());
  const Eigen::VectorXd d = Eigen::VectorXd::Constant(1, 1.05);
  ASSERT_TRUE((*p)->Observe(OneSample((*plant)->TrueOutputs()[0], 427.0)).ok());
  for (int k = 0; k < 30; ++k) {
    u[0] = 427.0 - 4.0 * std::sin(0.5 * k);
    ASSERT_TRUE((*plant)->Step(u, d, kTs).ok());
    ASSERT_TRUE((*p)->Observe(OneSample((*plant)->TrueOutputs()[0], u[0])).ok());
  }
  EXPECT_NEAR((*p)->disturbance()[0], 1.05, 2e-3);
  EXPECT_NE((*p)->Describe().find("eq. 5"), std::string::npos);
}

TEST(PhysicalModelPredictor, RejectsBadOptionsAndArguments) {
  PhysicalModelPredictorOptions o;
  EXPECT_EQ(PhysicalModelPredictor::Create(std::make_unique<CstrModel>(), o).status().code(),
            absl::StatusCode::kInvalidArgument);  // sample_period 0
  o.sample_period = kTs;
  EXPECT_EQ(PhysicalModelPredictor::Create(nullptr, o).status().code(),
            absl::StatusCode::kInvalidArgument);
  o.disturbance = Eigen::VectorXd::Zero(2);
  absl::Status s = PhysicalModelPredictor::Create(std::make_unique<CstrModel>(), o).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("disturbance"), std::string::npos) << s;
  o.disturbance.resize(0);
  o.identify = OnlineIdentificationOptions{3, 10, 0.0, 1.0, 5};
  s = PhysicalModelPredictor::Create(std::make_unique<CstrModel>(), o).status();
  EXPECT_NE(s.message().find("identify.index"), std::string::npos) << s;
  o.identify.reset();

  std::unique_ptr<PhysicalModelPredictor> p = MakeCstrPredictor(1.0, 1e-8);
  Eigen::MatrixXd pred;
  const History h = OneSample(0.505, 427.0);
  EXPECT_EQ(p->Predict(h, TestPlan(3), &pred, nullptr, nullptr).code(),
            absl::StatusCode::kFailedPrecondition);
  ASSERT_TRUE(p->Observe(h).ok());
  EXPECT_EQ(p->Predict(h, Eigen::MatrixXd(2, 3), &pred, nullptr, nullptr).code(),
            absl::StatusCode::kInvalidArgument);
  Eigen::MatrixXd nan_plan = TestPlan(3);
  nan_plan(0, 1) = std::nan("");
  s = p->Predict(h, nan_plan, &pred, nullptr, nullptr);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("plan(0, 1)"), std::string::npos) << s;
  History bad = h;
  bad.y = Eigen::MatrixXd::Zero(1, 3);
  s = p->Predict(bad, TestPlan(3), &pred, nullptr, nullptr);
  EXPECT_NE(s.message().find("history.y"), std::string::npos) << s;
  EXPECT_EQ(p->Observe(bad).code(), absl::StatusCode::kInvalidArgument);
}

// The NMPC objective's exact gradient (predictor Jacobian chained through Δu → u and the hold
// after Nc) against central differences of the objective itself.
TEST(Nmpc, GradientMatchesFiniteDifferencePhysical) {
  std::unique_ptr<PhysicalModelPredictor> p = MakeCstrPredictor(1.05, 1e-9, true);
  std::unique_ptr<PhysicalModelPredictor> p_fd = MakeCstrPredictor(1.05, 1e-12);
  const History h = OneSample(0.52, 421.0);
  ASSERT_TRUE(p->Observe(h).ok());
  ASSERT_TRUE(p_fd->Observe(h).ok());
  NmpcOptions o;
  o.horizon = 10;
  o.control_horizon = 4;
  o.move_weight = Eigen::VectorXd::Constant(1, 1e-6);
  o.u_min = Eigen::VectorXd::Constant(1, 400.0);
  o.u_max = Eigen::VectorXd::Constant(1, 450.0);
  o.du_max = Eigen::VectorXd::Constant(1, 5.0);
  NmpcRequest request;
  request.history = h;
  request.setpoint = Eigen::MatrixXd::Constant(1, 1, 0.505);
  absl::StatusOr<MoveProblem> problem =
      MoveProblem::Create(*p, o, request, Eigen::VectorXd::Constant(1, 0.001));
  ASSERT_TRUE(problem.ok()) << problem.status();
  absl::StatusOr<MoveProblem> problem_fd =
      MoveProblem::Create(*p_fd, o, request, Eigen::VectorXd::Constant(1, 0.001));
  ASSERT_TRUE(problem_fd.ok()) << problem_fd.status();
  Eigen::VectorXd x(4);
  x << -3.0, -2.0, 1.5, -0.5;
  MoveProblem::Evaluation ev;
  ASSERT_TRUE(problem->Evaluate(x, true, &ev).ok());
  Eigen::VectorXd fd(4);
  for (int i = 0; i < 4; ++i) {
    Eigen::VectorXd xp = x, xm = x;
    xp[i] += 0.05;
    xm[i] -= 0.05;
    MoveProblem::Evaluation ep, em;
    ASSERT_TRUE(problem_fd->Evaluate(xp, false, &ep).ok());
    ASSERT_TRUE(problem_fd->Evaluate(xm, false, &em).ok());
    fd[i] = (ep.objective - em.objective) / 0.1;
  }
  EXPECT_LE(RelativeError(ev.gradient, fd), 1e-5) << ev.gradient.transpose() << "\n"
                                                  << fd.transpose();
}

}  // namespace
}  // namespace fmpc
