#include "core/nmpc/nmpc.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include "core/nmpc/linear_predictor.h"
#include "core/nmpc/problem.h"
#include "testing/nmpc_test_models.h"
#include "testing/sanitizer_time_scale.h"

namespace fmpc {
namespace {

using ::fmpc::testing::SimulatedPlant;
using ::fmpc::testing::SisoArx;
using ::fmpc::testing::ToyNonlinearPredictor;
using ::fmpc::testing::TrackingNmpcOptions;
using ::fmpc::testing::TwoByTwoArx;

constexpr double kInf = std::numeric_limits<double>::infinity();

// max |a − b| / max(max |b|, floor): the relative error of a whole gradient.
double RelativeError(const Eigen::VectorXd& a, const Eigen::VectorXd& b, double floor = 1e-8) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(b.cwiseAbs().maxCoeff(), floor);
}

// Central differences of the objective and constraints of `problem` at x.
void CentralDifferences(const MoveProblem& problem, const Eigen::VectorXd& x, Eigen::VectorXd* grad,
                        Eigen::MatrixXd* jac) {
  grad->resize(x.size());
  jac->resize(problem.num_constraints(), x.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    const double h = 1e-6 * std::max(1.0, std::abs(x[i]));
    Eigen::VectorXd xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    MoveProblem::Evaluation ep, em;
    ASSERT_TRUE(problem.Evaluate(xp, false, &ep).ok());
    ASSERT_TRUE(problem.Evaluate(xm, false, &em).ok());
    (*grad)[i] = (ep.objective - em.objective) / (2.0 * h);
    jac->col(i) = (ep.constraints - em.constraints) / (2.0 * h);
  }
}

History RandomHistory(const Predictor& p, unsigned seed) {
  std::srand(seed);
  History h;
  h.y = Eigen::MatrixXd::Random(p.ny(), p.output_order() + 1);
  h.u = Eigen::MatrixXd::Random(p.nu(), p.input_order());
  return h;
}

void ExpectGradientMatches(const Predictor& predictor, const NmpcOptions& options,
                           const Eigen::VectorXd& bias, unsigned seed) {
  NmpcRequest request;
  request.history = RandomHistory(predictor, seed);
  request.setpoint = Eigen::MatrixXd::Random(predictor.ny(), options.horizon);
  absl::StatusOr<MoveProblem> problem = MoveProblem::Create(predictor, options, request, bias);
  ASSERT_TRUE(problem.ok()) << problem.status();
  Eigen::VectorXd x = 0.3 * Eigen::VectorXd::Random(problem->num_variables());
  x.tail(problem->num_slacks()) = x.tail(problem->num_slacks()).cwiseAbs();
  MoveProblem::Evaluation ev;
  ASSERT_TRUE(problem->Evaluate(x, true, &ev).ok());
  Eigen::VectorXd fd_grad;
  Eigen::MatrixXd fd_jac;
  CentralDifferences(*problem, x, &fd_grad, &fd_jac);
  EXPECT_LE(RelativeError(ev.gradient, fd_grad), 1e-5)
      << "analytic " << ev.gradient.transpose() << "\nfd " << fd_grad.transpose();
  if (problem->num_constraints() > 0) {
    const Eigen::Map<const Eigen::VectorXd> a(ev.constraint_jacobian.data(),
                                              ev.constraint_jacobian.size());
    const Eigen::Map<const Eigen::VectorXd> b(fd_jac.data(), fd_jac.size());
    EXPECT_LE(RelativeError(a, b), 1e-5);
  }
}

TEST(Nmpc, GradientMatchesFiniteDifference) {
  // Predictor level: LinearPredictor's analytic Jacobian.
  const LinearPredictor mimo = TwoByTwoArx();
  const History h = RandomHistory(mimo, 3);
  const Eigen::MatrixXd plan = Eigen::MatrixXd::Random(2, 6);
  Eigen::MatrixXd y, jac;
  ASSERT_TRUE(mimo.Predict(h, plan, &y, &jac, nullptr).ok());
  for (Eigen::Index col = 0; col < plan.size(); ++col) {
    Eigen::MatrixXd pp = plan, pm = plan;
    pp.data()[col] += 1e-6;
    pm.data()[col] -= 1e-6;
    Eigen::MatrixXd yp, ym;
    ASSERT_TRUE(mimo.Predict(h, pp, &yp, nullptr, nullptr).ok());
    ASSERT_TRUE(mimo.Predict(h, pm, &ym, nullptr, nullptr).ok());
    const Eigen::MatrixXd d = (yp - ym) / 2e-6;
    const Eigen::Map<const Eigen::VectorXd> fd(d.data(), d.size());
    EXPECT_LE((jac.col(col) - fd).cwiseAbs().maxCoeff(), 1e-7) << "plan entry " << col;
  }

  // Objective level: tracking + move suppression + soft limits, Nc < N0, with a bias.
  NmpcOptions options;
  options.horizon = 8;
  options.control_horizon = 3;
  options.move_weight = Eigen::Vector2d(0.2, 0.05);
  options.output_weight = Eigen::Vector2d(1.0, 3.0);
  options.soft_limits.y_max = Eigen::Vector2d(0.1, kInf);
  options.soft_limits.y_min = Eigen::Vector2d(-0.2, -0.1);
  options.soft_limits.linear_weight = Eigen::Vector2d(2.0, 1.0);
  options.soft_limits.quadratic_weight = Eigen::Vector2d(50.0, 10.0);
  ExpectGradientMatches(mimo, options, Eigen::Vector2d(0.05, -0.02), 7);

  // The paper's setting (Q = I, R = 0, Nc = N0) on a nonlinear model differentiated by jets.
  const ToyNonlinearPredictor toy;
  NmpcOptions paper;
  paper.horizon = 10;
  paper.control_horizon = 10;
  ExpectGradientMatches(toy, paper, Eigen::VectorXd(), 11);
  ExpectGradientMatches(SisoArx(), paper, Eigen::VectorXd(), 13);
}

// The test's own simulation of the SISO ARX of SisoArx(), independent of LinearPredictor.
std::vector<double> SimulateSiso(const History& h, const std::vector<double>& u) {
  double y1 = h.y(0, 0), y0 = h.y(0, 1), u_prev = h.u(0, 0);
  std::vector<double> out;
  for (double uk : u) {
    const double next = 1.5 * y0 - 0.7 * y1 + 0.5 * uk + 0.3 * u_prev;
    out.push_back(next);
    y1 = y0;
    y0 = next;
    u_prev = uk;
  }
  return out;
}

TEST(Nmpc, LinearPlantMatchesUnconstrainedOptimum) {
  const LinearPredictor plant = SisoArx();
  constexpr int kN0 = 10;
  constexpr int kNc = 4;
  const double q = 2.0, r = 0.1;
  for (HessianApproximation hessian :
       {HessianApproximation::kGaussNewton, HessianApproximation::kLimitedMemory}) {
    SCOPED_TRACE(hessian == HessianApproximation::kGaussNewton ? "gauss-newton" : "l-bfgs");
    NmpcOptions options;
    options.horizon = kN0;
    options.control_horizon = kNc;
    options.output_weight = Eigen::VectorXd::Constant(1, q);
    options.move_weight = Eigen::VectorXd::Constant(1, r);
    options.hessian = hessian;
    // Correctness, not speed: L-BFGS's ~50 iterations must not meet the 0.5 s default budget on
    // a loaded CI machine, where they can take more than a second.
    options.time_budget_s = 60.0;
    auto nmpc = Nmpc::Create(&plant, options);
    ASSERT_TRUE(nmpc.ok()) << nmpc.status();

    // Several unrelated samples through the same controller: the later solves reuse its Ipopt
    // session (ReOptimizeTNLP) and start from a warm start that is not the answer.
    for (int call = 0; call < 6; ++call) {
      SCOPED_TRACE(call);
      NmpcRequest request;
      request.history.y = Eigen::RowVector2d(0.3 + 0.1 * call, 0.5 - 0.2 * call);
      const double u_prev = call % 2 == 0 ? 0.2 + 0.05 * call : -0.3;
      request.history.u = Eigen::MatrixXd::Constant(1, 1, u_prev);
      request.setpoint = Eigen::MatrixXd(1, kN0);
      for (int i = 0; i < kN0; ++i) request.setpoint(0, i) = i < 5 ? 1.0 - 0.3 * call : 1.5;

      // ŷ = ŷ_free + G Δu; G's column l is the response to a unit step starting at l.
      const std::vector<double> free =
          SimulateSiso(request.history, std::vector<double>(kN0, u_prev));
      Eigen::MatrixXd g(kN0, kNc);
      for (int l = 0; l < kNc; ++l) {
        std::vector<double> u(kN0, u_prev);
        for (int j = l; j < kN0; ++j) u[j] += 1.0;
        const std::vector<double> y = SimulateSiso(request.history, u);
        for (int i = 0; i < kN0; ++i) g(i, l) = y[i] - free[i];
      }
      Eigen::VectorXd target(kN0);
      for (int i = 0; i < kN0; ++i) target[i] = request.setpoint(0, i) - free[i];
      const Eigen::MatrixXd hess = q * g.transpose() * g + r * Eigen::MatrixXd::Identity(kNc, kNc);
      const Eigen::VectorXd du_star = hess.ldlt().solve(q * g.transpose() * target);

      absl::StatusOr<NmpcResult> result = (*nmpc)->OptimizeMove(request);
      ASSERT_TRUE(result.ok()) << result.status();
      EXPECT_EQ(result->rung, Rung::kFullSolve) << result->fallback_reason;
      EXPECT_EQ(result->full_solve.termination, SolveTermination::kConverged)
          << result->full_solve.message;
      Eigen::VectorXd du(kNc);
      double u = u_prev;
      for (int j = 0; j < kNc; ++j) {
        du[j] = result->plan(0, j) - u;
        u = result->plan(0, j);
      }
      EXPECT_LE((du - du_star).cwiseAbs().maxCoeff(), 1e-6)
          << "nmpc " << du.transpose() << "\nlstsq " << du_star.transpose();
      // Inputs are held after Nc.
      for (int j = kNc; j < kN0; ++j) EXPECT_EQ(result->plan(0, j), result->plan(0, kNc - 1));
      const Eigen::VectorXd residual = g * du_star - target;
      const double j_star = q * residual.squaredNorm() + r * du_star.squaredNorm();
      EXPECT_NEAR(result->objective, j_star, 1e-8 * std::max(1.0, j_star));
    }
  }
}

struct LoopCase {
  const Predictor* model;
  NmpcOptions options;
  std::vector<Eigen::VectorXd> setpoints;  // switched every `period` steps
  int period;
};

// Runs a closed loop and checks every move against the bounds and rate limits.
void RunAndCheckLoop(const LoopCase& c, int* full_solves, Eigen::VectorXd* final_error,
                     std::vector<NmpcRequest>* requests = nullptr) {
  auto nmpc = Nmpc::Create(c.model, c.options);
  ASSERT_TRUE(nmpc.ok()) << nmpc.status();
  const int nu = c.model->nu();
  const int ny = c.model->ny();
  SimulatedPlant plant(c.model, Eigen::VectorXd::Zero(ny), Eigen::VectorXd::Zero(nu));
  *full_solves = 0;
  const int steps = c.period * static_cast<int>(c.setpoints.size());
  for (int k = 0; k < steps; ++k) {
    NmpcRequest request;
    request.history = plant.history();
    request.last_input = plant.last_input();
    request.setpoint = c.setpoints[k / c.period];
    if (requests != nullptr) requests->push_back(request);
    absl::StatusOr<NmpcResult> result = (*nmpc)->OptimizeMove(request);
    ASSERT_TRUE(result.ok()) << result.status();
    if (result->rung == Rung::kFullSolve) ++*full_solves;
    const Eigen::VectorXd& u = result->move;
    ASSERT_EQ(u.size(), nu);
    for (int i = 0; i < nu; ++i) {
      EXPECT_GE(u[i], c.options.u_min[i] - 1e-9) << "step " << k;
      EXPECT_LE(u[i], c.options.u_max[i] + 1e-9) << "step " << k;
      EXPECT_LE(std::abs(u[i] - plant.last_input()[i]), c.options.du_max[i] + 1e-9) << "step " << k;
    }
    // The whole plan respects them as well.
    Eigen::VectorXd prev = plant.last_input();
    for (int j = 0; j < result->plan.cols(); ++j) {
      for (int i = 0; i < nu; ++i) {
        EXPECT_GE(result->plan(i, j), c.options.u_min[i] - 1e-9);
        EXPECT_LE(result->plan(i, j), c.options.u_max[i] + 1e-9);
        EXPECT_LE(std::abs(result->plan(i, j) - prev[i]), c.options.du_max[i] + 1e-9);
      }
      prev = result->plan.col(j);
    }
    plant.Apply(u, Eigen::VectorXd::Zero(ny));
  }
  *final_error = plant.y() - c.setpoints.back();
}

// A nonlinear SISO toy whose first and third set-points need more input than the bounds allow.
LoopCase ToyLoop(const ToyNonlinearPredictor* toy) {
  LoopCase siso{toy, {}, {}, 15};
  siso.options.horizon = 10;
  siso.options.control_horizon = 4;
  siso.options.move_weight = Eigen::VectorXd::Constant(1, 0.01);
  siso.options.u_min = Eigen::VectorXd::Constant(1, -0.4);
  siso.options.u_max = Eigen::VectorXd::Constant(1, 0.6);
  siso.options.du_max = Eigen::VectorXd::Constant(1, 0.08);
  for (double ys : {3.0, -1.0, 2.5, 0.5})
    siso.setpoints.push_back(Eigen::VectorXd::Constant(1, ys));
  return siso;
}

// A 2×2 LTI plant with tight bounds and rates, and soft output limits.
LoopCase TwoByTwoLoop(const LinearPredictor* mimo) {
  LoopCase two{mimo, {}, {}, 12};
  two.options.horizon = 10;
  two.options.control_horizon = 3;
  two.options.move_weight = Eigen::Vector2d(0.01, 0.01);
  two.options.u_min = Eigen::Vector2d(-0.3, -0.5);
  two.options.u_max = Eigen::Vector2d(0.5, 0.4);
  two.options.du_max = Eigen::Vector2d(0.05, 0.1);
  two.options.soft_limits.y_max = Eigen::Vector2d(1.5, 1.5);
  two.setpoints = {Eigen::Vector2d(2.0, -1.0), Eigen::Vector2d(-1.0, 1.0),
                   Eigen::Vector2d(0.6, 0.5)};
  return two;
}

TEST(Nmpc, RespectsBoundsAndRates) {
  for (MoveSolver solver : {MoveSolver::kIpopt, MoveSolver::kSqp}) {
    SCOPED_TRACE(solver == MoveSolver::kSqp ? "sqp" : "ipopt");
    const ToyNonlinearPredictor toy;
    LoopCase siso = ToyLoop(&toy);
    siso.options.solver = solver;
    int full = 0;
    Eigen::VectorXd err;
    RunAndCheckLoop(siso, &full, &err);
    EXPECT_GE(full, 55);                // the solver, not the ladder, did the work
    EXPECT_LT(std::abs(err[0]), 0.05);  // the last, reachable set-point is tracked

    const LinearPredictor mimo = TwoByTwoArx();
    LoopCase two = TwoByTwoLoop(&mimo);
    two.options.solver = solver;
    RunAndCheckLoop(two, &full, &err);
    EXPECT_GE(full, 30);
  }
}

// The SQP solver and Ipopt on the same problems, each from the same (cold) start: every window of
// two closed loops, with bounds and rates binding, soft output limits, a nonlinear predictor.
TEST(Nmpc, SqpMatchesIpoptOnLoopWindows) {
  const ToyNonlinearPredictor toy;
  const LinearPredictor mimo = TwoByTwoArx();
  for (LoopCase c : {ToyLoop(&toy), TwoByTwoLoop(&mimo)}) {
    std::vector<NmpcRequest> windows;
    int full = 0;
    Eigen::VectorXd err;
    RunAndCheckLoop(c, &full, &err, &windows);
    ASSERT_GT(windows.size(), 30u);
    int converged = 0;
    for (size_t w = 0; w < windows.size(); ++w) {
      SCOPED_TRACE(w);
      NmpcOptions ipopt = c.options;
      ipopt.time_budget_s = 60.0;
      NmpcOptions sqp = ipopt;
      sqp.solver = MoveSolver::kSqp;
      auto a = Nmpc::Create(c.model, ipopt);
      auto b = Nmpc::Create(c.model, sqp);
      ASSERT_TRUE(a.ok() && b.ok());
      absl::StatusOr<NmpcResult> ra = (*a)->OptimizeMove(windows[w]);
      absl::StatusOr<NmpcResult> rb = (*b)->OptimizeMove(windows[w]);
      ASSERT_TRUE(ra.ok() && rb.ok());
      ASSERT_EQ(ra->rung, Rung::kFullSolve) << ra->fallback_reason;
      ASSERT_EQ(rb->rung, Rung::kFullSolve) << rb->fallback_reason;
      if (rb->full_solve.termination == SolveTermination::kConverged) ++converged;
      // The same optimum: the SQP objective no higher than Ipopt's (beyond its tolerance) and
      // the moves within a thousandth of the rate limit.
      EXPECT_LE(rb->objective, ra->objective + 1e-7 * std::max(1.0, ra->objective));
      for (Eigen::Index i = 0; i < rb->move.size(); ++i) {
        EXPECT_NEAR(rb->move[i], ra->move[i], 1e-3 * c.options.du_max[i]);
      }
      EXPECT_LT(rb->full_solve.iterations, ra->full_solve.iterations + 5);
    }
    EXPECT_EQ(converged, static_cast<int>(windows.size()));
  }
}

// kAuto is resolved at Create from the predictor: SQP for a smooth one (forwarded through a
// decorator), Ipopt for one that does not say it is smooth.
TEST(Nmpc, AutoSolverFollowsThePredictor) {
  const LinearPredictor linear = SisoArx();
  const ForwardingPredictor wrapped(&linear);
  const ToyNonlinearPredictor toy;  // smooth, but does not declare it
  NmpcOptions options;
  options.solver = MoveSolver::kAuto;
  for (const Predictor* p :
       {static_cast<const Predictor*>(&linear), static_cast<const Predictor*>(&wrapped)}) {
    auto nmpc = Nmpc::Create(p, options);
    ASSERT_TRUE(nmpc.ok()) << nmpc.status();
    EXPECT_EQ((*nmpc)->options().solver, MoveSolver::kSqp);
  }
  auto rule_like = Nmpc::Create(&toy, options);
  ASSERT_TRUE(rule_like.ok()) << rule_like.status();
  EXPECT_EQ((*rule_like)->options().solver, MoveSolver::kIpopt);
}

TEST(Nmpc, SqpSolvesALinearUnconstrainedProblemInOneStep) {
  const LinearPredictor plant = SisoArx();
  NmpcOptions options = TrackingNmpcOptions(1, 10, 4, 0.1);
  options.output_weight = Eigen::VectorXd::Constant(1, 2.0);
  options.solver = MoveSolver::kSqp;
  auto nmpc = Nmpc::Create(&plant, options);
  ASSERT_TRUE(nmpc.ok()) << nmpc.status();
  NmpcRequest request;
  request.history.y = Eigen::RowVector2d(0.3, 0.5);
  request.history.u = Eigen::MatrixXd::Constant(1, 1, 0.2);
  request.setpoint = Eigen::MatrixXd::Constant(1, 1, 1.0);
  absl::StatusOr<NmpcResult> result = (*nmpc)->OptimizeMove(request);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->full_solve.termination, SolveTermination::kConverged)
      << result->full_solve.message;
  // One step to the optimum, a second iteration to see that it is one.
  EXPECT_LE(result->full_solve.iterations, 2);
  EXPECT_EQ(result->full_solve.gradient_evaluations, 2);

  options.hessian = HessianApproximation::kLimitedMemory;
  const absl::StatusOr<std::unique_ptr<Nmpc>> refused = Nmpc::Create(&plant, options);
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(refused.status().message()), ::testing::HasSubstr("hessian"));
}

TEST(Nmpc, BiasIsTheOneStepPredictionErrorAndShrinksOffset) {
  // The plant has an unmeasured constant disturbance the model does not know about.
  const LinearPredictor model = TwoByTwoArx();
  const LinearPredictor plant_model = TwoByTwoArx(Eigen::Vector2d(0.05, -0.04));
  const Eigen::Vector2d ys(0.5, 0.3);
  Eigen::Vector2d final_error[3];
  const DisturbanceModel models[3] = {DisturbanceModel::kNone, DisturbanceModel::kBias,
                                      DisturbanceModel::kStepBias};
  for (int d = 0; d < 3; ++d) {
    SCOPED_TRACE(d);
    NmpcOptions options = TrackingNmpcOptions(2, 10, 3, 0.01);
    options.disturbance = models[d];
    auto nmpc = Nmpc::Create(&model, options);
    ASSERT_TRUE(nmpc.ok());
    SimulatedPlant plant(&plant_model, Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero());
    for (int k = 0; k < 40; ++k) {
      NmpcRequest request;
      request.history = plant.history();
      request.setpoint = ys;
      absl::StatusOr<NmpcResult> result = (*nmpc)->OptimizeMove(request);
      ASSERT_TRUE(result.ok());
      ASSERT_EQ(result->bias.rows(), 2);
      ASSERT_EQ(result->bias.cols(), 10);
      if (d == 0) {
        EXPECT_TRUE(result->bias.isZero());
      }
      if (d > 0 && k > 2) {
        // ŷ_{k|k−1} was exact up to the disturbance, so b_1 is the disturbance itself.
        EXPECT_NEAR(result->bias(0, 0), 0.05, 1e-9);
        EXPECT_NEAR(result->bias(1, 0), -0.04, 1e-9);
      }
      if (d == 1) {
        EXPECT_EQ(result->bias.col(9), result->bias.col(0));  // one constant
      }
      plant.Apply(result->move, Eigen::Vector2d::Zero());
    }
    final_error[d] = plant.y() - ys;
  }
  EXPECT_GT(final_error[0].cwiseAbs().maxCoeff(), 0.02);  // offset without the correction
  // Eq. 7's constant one-step bias shrinks the offset tenfold. It does not remove it with a
  // predictor that restarts from the measured y_k (series-parallel): the model's own dynamics
  // still pull steps 2…N0 toward its undisturbed steady state (docs/NMPC.md).
  EXPECT_LT(final_error[1].cwiseAbs().maxCoeff(), 0.1 * final_error[0].cwiseAbs().maxCoeff());
  EXPECT_GT(final_error[1].cwiseAbs().maxCoeff(), 1e-3);
  // The i-step bias removes it.
  EXPECT_LT(final_error[2].cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Nmpc, BiasRestartsWhenTheHistoryIsNotContiguous) {
  const LinearPredictor model = TwoByTwoArx();
  NmpcOptions options;
  options.horizon = 5;
  options.control_horizon = 2;
  options.disturbance = DisturbanceModel::kStepBias;
  auto nmpc = Nmpc::Create(&model, options);
  ASSERT_TRUE(nmpc.ok());
  NmpcRequest request;
  request.history.y = Eigen::Vector2d(0.1, 0.2);
  request.history.u = Eigen::Vector2d(0.0, 0.0);
  request.setpoint = Eigen::Vector2d(0.5, 0.3);
  ASSERT_TRUE((*nmpc)->OptimizeMove(request).ok());
  request.history.u = Eigen::Vector2d(0.3, -0.3);  // not the move just returned: fine (applied)
  request.history.y = Eigen::Vector2d(0.7, 0.7);
  absl::StatusOr<NmpcResult> r = (*nmpc)->OptimizeMove(request);
  ASSERT_TRUE(r.ok());
  EXPECT_FALSE(r->bias.isZero());  // n = 0: any new y_k continues the window
  // A window of the wrong length cannot continue the previous one.
  const LinearPredictor siso = SisoArx();
  NmpcOptions o1 = options;
  auto nmpc1 = Nmpc::Create(&siso, o1);
  ASSERT_TRUE(nmpc1.ok());
  NmpcRequest a;
  a.history.y = Eigen::RowVector2d(0.1, 0.2);
  a.history.u = Eigen::MatrixXd::Zero(1, 1);
  a.setpoint = Eigen::MatrixXd::Constant(1, 1, 0.5);
  ASSERT_TRUE((*nmpc1)->OptimizeMove(a).ok());
  a.history.y = Eigen::RowVector2d(0.9, 0.4);  // y_{k−1} should have been 0.2
  r = (*nmpc1)->OptimizeMove(a);
  ASSERT_TRUE(r.ok());
  EXPECT_TRUE(r->bias.isZero());
  EXPECT_THAT(r->fallback_reason, ::testing::HasSubstr("does not continue"));
}

// The plant's outputs as a DCS would measure them: the newest y plus Gaussian noise, kept in a
// window of its own so that consecutive calls' windows continue each other.
class NoisyWindow {
 public:
  NoisyWindow(const SimulatedPlant& plant, double sigma, unsigned seed)
      : rng_(seed), noise_(0.0, sigma), y_(plant.history().y) {}
  History Measure(const SimulatedPlant& plant) {
    const Eigen::Index c = y_.cols();
    if (c > 1) {
      const Eigen::MatrixXd tail = y_.rightCols(c - 1);
      y_.leftCols(c - 1) = tail;
    }
    Eigen::VectorXd y = plant.y();
    for (Eigen::Index r = 0; r < y.size(); ++r) y[r] += noise_(rng_);
    y_.col(c - 1) = y;
    return History{y_, plant.history().u};
  }

 private:
  std::mt19937 rng_;
  std::normal_distribution<double> noise_;
  Eigen::MatrixXd y_;
};

// A constant output disturbance that starts while the loop sits at its set point: the
// observer's estimate converges to it, the move absorbs it, and no offset remains.
TEST(Estimator, NoOffsetUnderStepDisturbance) {
  const LinearPredictor model = TwoByTwoArx();
  const Eigen::Vector2d ys(0.5, 0.3);
  const Eigen::Vector2d step(0.05, -0.04);  // added to every y_{k+1} from sample 40 on
  NmpcOptions options = TrackingNmpcOptions(2, 10, 3, 0.01);
  options.disturbance = DisturbanceModel::kObserver;
  auto nmpc = Nmpc::Create(&model, options);
  ASSERT_TRUE(nmpc.ok());
  SimulatedPlant plant(&model, Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero());
  Eigen::VectorXd d;
  double worst_after_step = 0.0;
  for (int k = 0; k < 200; ++k) {
    if (k == 40) {
      ASSERT_LT((plant.y() - ys).cwiseAbs().maxCoeff(), 1e-4);  // settled
    }
    NmpcRequest request;
    request.history = plant.history();
    request.setpoint = ys;
    absl::StatusOr<NmpcResult> result = (*nmpc)->OptimizeMove(request);
    ASSERT_TRUE(result.ok());
    EXPECT_THAT(result->fallback_reason, ::testing::Not(::testing::HasSubstr("observer")));
    d = result->bias.col(0);
    plant.Apply(result->move, k >= 40 ? Eigen::VectorXd(step) : Eigen::VectorXd::Zero(2));
    if (k > 40) {
      worst_after_step = std::max(worst_after_step, (plant.y() - ys).cwiseAbs().maxCoeff());
    }
  }
  EXPECT_GT(worst_after_step, 0.01);                        // the step did disturb the loop ...
  EXPECT_LT((plant.y() - ys).cwiseAbs().maxCoeff(), 1e-4);  // ... and leaves no offset
  // The estimate carries the disturbance, seen through the plant's dynamics (of its sign).
  EXPECT_GT(d[0], 0.0);
  EXPECT_LT(d[1], 0.0);
}

TEST(Nmpc, ObserverKeepsMeasurementNoiseOutOfTheMoves) {
  const LinearPredictor model = SisoArx();
  const Eigen::VectorXd ys = Eigen::VectorXd::Constant(1, 1.0);
  double travel[2] = {0.0, 0.0};
  double iae[2] = {0.0, 0.0};
  const DisturbanceModel models[2] = {DisturbanceModel::kNone, DisturbanceModel::kObserver};
  for (int d = 0; d < 2; ++d) {
    NmpcOptions options = TrackingNmpcOptions(1, 10, 3, 0.01);
    options.disturbance = models[d];
    auto nmpc = Nmpc::Create(&model, options);
    ASSERT_TRUE(nmpc.ok());
    SimulatedPlant plant(&model, ys, Eigen::VectorXd::Constant(1, 0.5));
    NoisyWindow measured(plant, 0.05, 3);
    Eigen::VectorXd u_prev = plant.last_input();
    for (int k = 0; k < 200; ++k) {
      NmpcRequest request;
      request.history = measured.Measure(plant);
      request.setpoint = ys;
      absl::StatusOr<NmpcResult> result = (*nmpc)->OptimizeMove(request);
      ASSERT_TRUE(result.ok());
      travel[d] += (result->move - u_prev).cwiseAbs().sum();
      u_prev = result->move;
      plant.Apply(result->move, Eigen::VectorXd::Zero(1));
      iae[d] += (plant.y() - ys).cwiseAbs().sum();
    }
  }
  // The same plant at its set point: every move answers noise. The observer halves them at
  // least, and the true output stays closer to the set point.
  EXPECT_LT(travel[1], 0.5 * travel[0]);
  EXPECT_LT(iae[1], iae[0]);
}

TEST(Nmpc, ManyCallsOnOneControllerKeepConverging) {
  // Solves on one controller reuse its Ipopt application; no state of earlier solves (such as a
  // CPU clock started at the first one) may cut later solves short.
  const ToyNonlinearPredictor toy;
  NmpcOptions options = testing::BoxedNmpcOptions(1, 10, 4, 0.01, 1.0, 0.1);
  // Far more than one solve needs, less than all of them (both scale alike under a sanitizer).
  options.time_budget_s = 0.2 * ::fmpc::testing::kSanitizerTimeScale;
  auto nmpc = Nmpc::Create(&toy, options);
  ASSERT_TRUE(nmpc.ok());
  SimulatedPlant plant(&toy, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Zero(1));
  int moving_solves = 0;
  for (int k = 0; k < 150; ++k) {
    NmpcRequest request;
    request.history = plant.history();
    request.setpoint = Eigen::MatrixXd::Constant(1, 1, (k / 15) % 2 == 0 ? 1.0 : -0.5);
    absl::StatusOr<NmpcResult> result = (*nmpc)->OptimizeMove(request);
    ASSERT_TRUE(result.ok());
    EXPECT_EQ(result->full_solve.termination, SolveTermination::kConverged)
        << "call " << k << ": " << result->full_solve.message;
    if (result->full_solve.iterations > 0) ++moving_solves;
    plant.Apply(result->move, Eigen::VectorXd::Zero(1));
  }
  EXPECT_GT(moving_solves, 20);  // set-point steps need real iterations, not warm starts
}

TEST(Nmpc, SoftOutputLimitTradesTrackingForSlack) {
  const LinearPredictor plant = SisoArx();
  NmpcOptions options = TrackingNmpcOptions(1, 10, 3, 0.01);
  options.soft_limits.y_max = Eigen::VectorXd::Constant(1, 0.8);
  options.soft_limits.quadratic_weight = Eigen::VectorXd::Constant(1, 1e4);
  auto nmpc = Nmpc::Create(&plant, options);
  ASSERT_TRUE(nmpc.ok());
  NmpcRequest request;
  request.history.y = Eigen::RowVector2d(0.0, 0.0);
  request.history.u = Eigen::MatrixXd::Zero(1, 1);
  request.setpoint = Eigen::MatrixXd::Constant(1, 1, 1.0);  // above the soft limit
  absl::StatusOr<NmpcResult> result = (*nmpc)->OptimizeMove(request);
  ASSERT_TRUE(result.ok());
  ASSERT_EQ(result->rung, Rung::kFullSolve) << result->fallback_reason;
  // The heavy slack weight keeps the predictions near the limit, not at the set-point.
  EXPECT_LT(result->prediction.maxCoeff(), 0.82);
  EXPECT_GT(result->prediction.maxCoeff(), 0.7);
  EXPECT_LT(result->slack[0], 0.02);
}

TEST(Nmpc, WarmStartNeedsFewerIterations) {
  const ToyNonlinearPredictor toy;
  NmpcOptions options = TrackingNmpcOptions(1, 10, 4, 0.05);
  auto nmpc = Nmpc::Create(&toy, options);
  ASSERT_TRUE(nmpc.ok());
  SimulatedPlant plant(&toy, Eigen::VectorXd::Zero(1), Eigen::VectorXd::Zero(1));
  int first = 0, later = 0;
  for (int k = 0; k < 8; ++k) {
    NmpcRequest request;
    request.history = plant.history();
    request.setpoint = Eigen::MatrixXd::Constant(1, 1, 1.0);
    absl::StatusOr<NmpcResult> result = (*nmpc)->OptimizeMove(request);
    ASSERT_TRUE(result.ok());
    ASSERT_EQ(result->rung, Rung::kFullSolve);
    if (k == 0) first = result->full_solve.iterations;
    if (k == 7) later = result->full_solve.iterations;
    plant.Apply(result->move, Eigen::VectorXd::Zero(1));
  }
  EXPECT_LT(later, first);
}

// A predictor whose Jacobian is zero: the extreme of a piecewise-constant rule model, where
// the optimizer sees no descent direction at all and stops where it started.
class FlatJacobianPredictor final : public ForwardingPredictor {
 public:
  using ForwardingPredictor::ForwardingPredictor;
  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override {
    const absl::Status s =
        ForwardingPredictor::Predict(history, plan, prediction, jacobian, quality);
    if (jacobian != nullptr) jacobian->setZero();
    return s;
  }
};

// ŷ_{k+1+t} = y_k + 0.2 + |u_{k+t} − 0.3|: with the set point at y_k the objective
// Σ (0.2 + |u − 0.3|)² has its minimum on a kink (slopes ±0.4 per step), so the gradient never
// vanishes and Ipopt cannot meet tol: the shape of a rule predictor's minimum between rules.
class KinkedPredictor final : public Predictor {
 public:
  int ny() const override { return 1; }
  int nu() const override { return 1; }
  int output_order() const override { return 0; }
  int input_order() const override { return 1; }
  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override {
    const Eigen::Index steps = plan.cols();
    if (prediction != nullptr) prediction->resize(1, steps);
    if (jacobian != nullptr) jacobian->setZero(steps, steps);
    for (Eigen::Index t = 0; t < steps; ++t) {
      const double d = plan(0, t) - 0.3;
      if (prediction != nullptr) (*prediction)(0, t) = history.y(0, 0) + 0.2 + std::abs(d);
      if (jacobian != nullptr) (*jacobian)(t, t) = d >= 0.0 ? 1.0 : -1.0;
    }
    if (quality != nullptr) {
      quality->coverage = Eigen::VectorXd::Ones(steps);
      quality->extrapolated_steps = 0;
    }
    return absl::OkStatus();
  }
};

TEST(Nmpc, StalledSolveStopsAtItsBestPoint) {
  const KinkedPredictor kinked;
  NmpcRequest request;
  request.history.y = Eigen::MatrixXd::Constant(1, 1, 1.0);
  request.history.u = Eigen::MatrixXd::Constant(1, 1, 0.9);
  request.setpoint = Eigen::MatrixXd::Constant(1, 1, 1.0);
  NmpcOptions options;
  options.horizon = 5;
  options.control_horizon = 1;
  options.u_min = Eigen::VectorXd::Constant(1, -1.0);
  options.u_max = Eigen::VectorXd::Constant(1, 1.0);
  options.relaxed.enabled = false;
  // The stop under test is the stall rule, not the wall budget (hit first under TSan).
  options.time_budget_s = 0.5 * ::fmpc::testing::kSanitizerTimeScale;

  options.stall_iterations = 0;  // Ipopt alone: it cannot certify the kink
  auto plain = Nmpc::Create(&kinked, options);
  ASSERT_TRUE(plain.ok());
  absl::StatusOr<NmpcResult> without = (*plain)->OptimizeMove(request);
  ASSERT_TRUE(without.ok()) << without.status();
  EXPECT_NE(without->full_solve.termination, SolveTermination::kConverged);
  EXPECT_NE(without->full_solve.termination, SolveTermination::kStalled);

  options.stall_iterations = 10;
  auto guarded = Nmpc::Create(&kinked, options);
  ASSERT_TRUE(guarded.ok());
  absl::StatusOr<NmpcResult> with = (*guarded)->OptimizeMove(request);
  ASSERT_TRUE(with.ok()) << with.status();
  EXPECT_EQ(with->full_solve.termination, SolveTermination::kStalled) << with->full_solve.message;
  EXPECT_EQ(with->rung, Rung::kFullSolve);
  EXPECT_LT(with->full_solve.iterations, without->full_solve.iterations);
  EXPECT_LT(with->full_solve.iterations, 40);
  EXPECT_NEAR(with->move[0], 0.3, 1e-3);
  // The stop gives up no objective: the best point is as good as the one found without it.
  EXPECT_LE(with->objective, without->objective + 1e-9);
}

TEST(Nmpc, RampScreeningEscapesAFlatModelAndReportsIt) {
  const LinearPredictor model = SisoArx();
  const FlatJacobianPredictor flat(&model);
  NmpcOptions options;
  options.horizon = 10;
  options.control_horizon = 3;
  options.u_min = Eigen::VectorXd::Constant(1, -1.0);
  options.u_max = Eigen::VectorXd::Constant(1, 1.0);
  options.du_max = Eigen::VectorXd::Constant(1, 0.2);
  NmpcRequest request;
  request.history.y = Eigen::MatrixXd::Zero(1, 2);
  request.history.u = Eigen::MatrixXd::Zero(1, 1);
  request.setpoint = Eigen::MatrixXd::Constant(1, 1, 1.0);

  auto plain = Nmpc::Create(&flat, options);
  ASSERT_TRUE(plain.ok()) << plain.status();
  absl::StatusOr<NmpcResult> stuck = (*plain)->OptimizeMove(request);
  ASSERT_TRUE(stuck.ok()) << stuck.status();
  EXPECT_FALSE(stuck->screened);
  EXPECT_NEAR(stuck->move[0], 0.0, 1e-9);  // no gradient: the solver does not move

  options.screen_ramps = true;
  auto screened = Nmpc::Create(&flat, options);
  ASSERT_TRUE(screened.ok()) << screened.status();
  absl::StatusOr<NmpcResult> r = (*screened)->OptimizeMove(request);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->screened);
  // The set point needs more input: the chosen ramp climbs, within the rate limit.
  EXPECT_GT(r->move[0], 0.05);
  EXPECT_LE(r->move[0], 0.2 + 1e-12);
  EXPECT_LT(r->objective, stuck->objective);
  // The reported plan and prediction are the applied ramp's.
  ASSERT_EQ(r->plan.cols(), 10);
  EXPECT_NEAR(r->plan(0, 0), r->move[0], 1e-12);
  for (int j = 3; j < 10; ++j) EXPECT_EQ(r->plan(0, j), r->plan(0, 2)) << j;  // held after Nc
  Eigen::MatrixXd expected;
  ASSERT_TRUE(model.Predict(request.history, r->plan, &expected, nullptr, nullptr).ok());
  EXPECT_LT((r->prediction - expected).cwiseAbs().maxCoeff(), 1e-12);

  // Without finite rate limits there is no ramp to screen: the flag is ignored.
  options.du_max = Eigen::VectorXd();
  auto unlimited = Nmpc::Create(&flat, options);
  ASSERT_TRUE(unlimited.ok()) << unlimited.status();
  absl::StatusOr<NmpcResult> u = (*unlimited)->OptimizeMove(request);
  ASSERT_TRUE(u.ok()) << u.status();
  EXPECT_FALSE(u->screened);
}

}  // namespace
}  // namespace fmpc
