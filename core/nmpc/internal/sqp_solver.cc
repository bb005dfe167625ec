#include "core/nmpc/internal/sqp_solver.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/nmpc/internal/dense_qp.h"

namespace fmpc::internal {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kInfinity = std::numeric_limits<double>::infinity();

// Armijo's sufficient-decrease fraction and the shortest step tried.
constexpr double kArmijo = 1e-4;
constexpr double kShortestStep = 1.0 / 1024.0;
// The Levenberg–Marquardt term added to the Gauss–Newton Hessian, relative to its largest
// diagonal entry: it keeps the QP strictly convex where a late move does not affect the
// prediction (or a slack has no quadratic weight), and is too small to change a converged point.
constexpr double kRegularization = 1e-9;
// The secant step of a plateau escape, as a fraction of each move's half-width of bounds (the
// rate limit): wide enough to see past the dead zones of a rule predictor around a held input,
// small against the moves a solve makes.
constexpr double kSecantFraction = 0.02;

class SqpRun {
 public:
  SqpRun(const MoveProblem& problem, const SolverSettings& settings)
      : problem_(problem), settings_(settings), start_(Clock::now()) {
    problem.Bounds(&x_lo_, &x_hi_, &g_lo_, &g_hi_);
  }

  MoveSolution Run(const Eigen::VectorXd& x0);

 private:
  bool Evaluate(const Eigen::VectorXd& x, bool with_derivatives, MoveProblem::Evaluation* ev) {
    const absl::Status st = problem_.Evaluate(x, with_derivatives, ev);
    ++(with_derivatives ? gradient_evaluations_ : function_evaluations_);
    if (!st.ok() && first_error_.empty()) first_error_ = std::string(st.message());
    return st.ok() && std::isfinite(ev->merit);
  }
  // x with its slacks at the smallest values the soft limits need, evaluated with derivatives.
  bool MoveTo(Eigen::VectorXd x, const MoveProblem::Evaluation& at_x);
  // The QP of the step from x_ on the model `at` (an evaluation at x_ with derivatives).
  DenseQp StepProblem(const MoveProblem::Evaluation& at) const;
  // On a plateau of the predictor (no sensitivity at x_): one step on the secant model at the
  // scale of a fraction of the rate limits; true when it decreased the merit.
  bool EscapePlateau();
  // Backtracks along d from x_; true when a point with sufficient decrease was accepted.
  bool LineSearch(const Eigen::VectorXd& d, double predicted);
  bool Stalled();
  MoveSolution Finish(SolveTermination termination, std::string message) const;

  const MoveProblem& problem_;
  const SolverSettings& settings_;
  const Clock::time_point start_;
  Eigen::VectorXd x_lo_, x_hi_, g_lo_, g_hi_;
  Eigen::VectorXd x_;
  MoveProblem::Evaluation ev_;  // at x_, with derivatives
  std::deque<double> merits_;   // after each iteration, for the stall rule
  int iterations_ = 0;
  int function_evaluations_ = 0;
  int gradient_evaluations_ = 0;
  std::string first_error_;
};

bool SqpRun::MoveTo(Eigen::VectorXd x, const MoveProblem::Evaluation& at_x) {
  x.tail(problem_.num_slacks()) = at_x.minimal_slack;
  MoveProblem::Evaluation ev;
  if (!Evaluate(x, true, &ev)) return false;
  x_ = std::move(x);
  ev_ = std::move(ev);
  return true;
}

DenseQp SqpRun::StepProblem(const MoveProblem::Evaluation& at) const {
  DenseQp qp;
  const Eigen::Index n = x_.size();
  qp.hessian = at.gauss_newton_hessian;
  const double scale = std::max(qp.hessian.diagonal().cwiseAbs().maxCoeff(), 1e-300);
  qp.hessian.diagonal().array() += kRegularization * scale;
  qp.gradient = at.gradient;
  qp.x_lo = x_lo_ - x_;
  qp.x_hi = x_hi_ - x_;
  qp.rows = at.constraint_jacobian;
  qp.row_lo = g_lo_ - at.constraints;
  qp.row_hi = g_hi_ - at.constraints;
  // A bound the iterate sits on (to rounding) is a bound of the step at exactly zero.
  for (Eigen::Index j = 0; j < n; ++j) {
    qp.x_lo[j] = std::min(qp.x_lo[j], 0.0);
    qp.x_hi[j] = std::max(qp.x_hi[j], 0.0);
  }
  for (Eigen::Index i = 0; i < problem_.num_input_rows(); ++i) {
    qp.row_lo[i] = std::min(qp.row_lo[i], 0.0);
    qp.row_hi[i] = std::max(qp.row_hi[i], 0.0);
  }
  return qp;
}

bool SqpRun::LineSearch(const Eigen::VectorXd& d, double predicted) {
  for (double alpha = 1.0; alpha >= kShortestStep; alpha *= 0.5) {
    MoveProblem::Evaluation trial;
    const Eigen::VectorXd x = x_ + alpha * d;
    if (!Evaluate(x, false, &trial)) continue;
    if (trial.merit <= ev_.merit - kArmijo * alpha * predicted) return MoveTo(x, trial);
  }
  return false;
}

bool SqpRun::EscapePlateau() {
  const int nm = problem_.num_moves();
  Eigen::VectorXd step(nm);
  for (int l = 0; l < nm; ++l) {
    const double half_width = 0.5 * (x_hi_[l] - x_lo_[l]);
    step[l] = std::isfinite(half_width) ? kSecantFraction * half_width
                                        : 1e-3 * std::max(1.0, std::abs(x_[l]));
  }
  MoveProblem::Evaluation secant;
  function_evaluations_ += 2 * nm + 1;
  if (!problem_.EvaluateSecant(x_, step, &secant).ok()) return false;
  const DenseQp qp = StepProblem(secant);
  const DenseQpSolution s = SolveDenseQp(qp);
  if (s.status != DenseQpStatus::kOptimal) return false;
  const double predicted = -(qp.gradient.dot(s.x) + 0.5 * s.x.dot(qp.hessian * s.x));
  return predicted > 0.0 && LineSearch(s.x, predicted);
}

bool SqpRun::Stalled() {
  merits_.push_back(ev_.merit);
  const int window = settings_.stall_iterations;
  if (window <= 0) return false;
  while (static_cast<int>(merits_.size()) > window + 1) merits_.pop_front();
  if (static_cast<int>(merits_.size()) <= window) return false;
  const double gain = merits_.front() - merits_.back();
  return gain <= settings_.tolerance * std::max(1.0, std::abs(ev_.merit));
}

MoveSolution SqpRun::Finish(SolveTermination termination, std::string message) const {
  MoveSolution out;
  SolveSummary& s = out.summary;
  s.termination = termination;
  s.message = std::move(message);
  if (!first_error_.empty()) absl::StrAppend(&s.message, "; predictor: ", first_error_);
  s.iterations = iterations_;
  s.function_evaluations = function_evaluations_;
  s.gradient_evaluations = gradient_evaluations_;
  s.wall_time_s = std::chrono::duration<double>(Clock::now() - start_).count();
  s.num_variables = problem_.num_variables();
  s.num_constraints = problem_.num_constraints();
  s.objective = IsUsable(termination) ? ev_.merit : std::numeric_limits<double>::infinity();
  if (IsUsable(termination)) out.x = problem_.Project(x_);
  return out;
}

MoveSolution SqpRun::Run(const Eigen::VectorXd& x0) {
  MoveProblem::Evaluation at_start;
  const Eigen::VectorXd x = problem_.Project(x0);
  if (!Evaluate(x, false, &at_start) || !MoveTo(x, at_start)) {
    return Finish(SolveTermination::kFailed, "sqp: the starting plan cannot be evaluated");
  }
  while (true) {
    if (iterations_ >= settings_.max_iterations) {
      return Finish(SolveTermination::kIterationLimit, "sqp: iteration limit");
    }
    if (Clock::now() >= settings_.deadline) {
      return Finish(SolveTermination::kTimeLimit, "sqp: time limit");
    }
    ++iterations_;
    const DenseQp qp = StepProblem(ev_);
    const DenseQpSolution step = SolveDenseQp(qp);
    if (step.status != DenseQpStatus::kOptimal) {
      return Finish(SolveTermination::kStalled, "sqp: the step's QP has no solution");
    }
    const Eigen::VectorXd& d = step.x;
    const double predicted = -(qp.gradient.dot(d) + 0.5 * d.dot(qp.hessian * d));
    const double merit = std::abs(ev_.merit);
    if (predicted <= settings_.tolerance * merit ||
        d.lpNorm<Eigen::Infinity>() <= 1e-12 * (1.0 + x_.lpNorm<Eigen::Infinity>())) {
      if (ev_.max_sensitivity == 0.0 && ev_.merit > 0.0 && EscapePlateau()) continue;
      return Finish(SolveTermination::kConverged, "sqp: converged");
    }
    if (!LineSearch(d, predicted)) {
      if (predicted <= settings_.acceptable_tolerance * std::max(1.0, merit)) {
        return Finish(SolveTermination::kConverged, "sqp: converged to acceptable level");
      }
      return Finish(SolveTermination::kStalled,
                    absl::StrCat("STALLED: no decrease along the step (predicted ", predicted,
                                 ", merit ", ev_.merit, ")"));
    }
    if (Stalled()) {
      return Finish(SolveTermination::kStalled,
                    absl::StrCat("STALLED: no gain in merit for ", settings_.stall_iterations,
                                 " iterations"));
    }
  }
}

}  // namespace

MoveSolution SolveBySqp(const MoveProblem& problem, const Eigen::VectorXd& x0,
                        const std::vector<Eigen::VectorXd>& alternatives,
                        const SolverSettings& settings) noexcept {
  MoveSolution first = SqpRun(problem, settings).Run(x0);
  const double reached = IsUsable(first.summary.termination) ? first.summary.objective : kInfinity;
  // The alternative with the lowest merit, if it beats the point reached.
  const Eigen::VectorXd* better = nullptr;
  double lowest = reached - settings.tolerance * std::max(1.0, std::abs(reached));
  for (const Eigen::VectorXd& x : alternatives) {
    MoveProblem::Evaluation ev;
    ++first.summary.function_evaluations;
    if (problem.Evaluate(problem.Project(x), false, &ev).ok() && ev.merit < lowest) {
      lowest = ev.merit;
      better = &x;
    }
  }
  if (better == nullptr) return first;
  MoveSolution second = SqpRun(problem, settings).Run(*better);
  MoveSolution& kept =
      IsUsable(second.summary.termination) && second.summary.objective < reached ? second : first;
  const MoveSolution& other = &kept == &first ? second : first;
  kept.summary.iterations += other.summary.iterations;
  kept.summary.function_evaluations += other.summary.function_evaluations;
  kept.summary.gradient_evaluations += other.summary.gradient_evaluations;
  kept.summary.wall_time_s = first.summary.wall_time_s + second.summary.wall_time_s;
  return std::move(kept);
}

}  // namespace fmpc::internal
