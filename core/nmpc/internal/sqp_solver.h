// A sequential quadratic programming solver of the move problem, for the problems NMPC poses
// every sample: a few to a few tens of variables, bounds, linear input rows and soft output
// rows. Private to core/nmpc: fmpc::Nmpc selects it with NmpcOptions::solver.
//
// Each iteration linearizes the prediction at the current plan (one Predict with Jacobian),
// solves the dense QP of the Gauss–Newton model (dense_qp.h) — the objective's Gauss–Newton
// Hessian, the input rows exactly, the soft rows linearized — and backtracks along the step on
// the merit (the objective with the smallest slacks) until it decreases sufficiently (Armijo).
// The iterate therefore stays hard-feasible and its merit never increases, so the returned
// point is the best one evaluated. Started from the previous plan shifted by one sample, a
// solve on a smooth predictor typically ends after one to three iterations: the real-time
// iteration idea (Diehl et al.) with convergence checked rather than assumed.
//
// Terminations (SolveSummary): kConverged when the QP predicts a decrease of at most
// tolerance·|merit| or the step vanishes, or when the line search finds no decrease and the
// predicted one is within acceptable_tolerance·max(1, |merit|) (a kink of a rule predictor at
// its optimum); kStalled when the line search finds no decrease otherwise, or the merit gained
// no more than tolerance·max(1, |merit|) over stall_iterations iterations; kIterationLimit,
// kTimeLimit (checked once per iteration); kFailed when the first evaluation fails.
//
// Thread-safety: a pure function of its arguments (the predictor's Predict must be callable).
#ifndef FMPC_CORE_NMPC_INTERNAL_SQP_SOLVER_H_
#define FMPC_CORE_NMPC_INTERNAL_SQP_SOLVER_H_

#include <Eigen/Core>
#include <vector>

#include "core/nmpc/internal/move_solver.h"
#include "core/nmpc/problem.h"

namespace fmpc::internal {

// Solves from x0 (projected onto the hard constraints first); then, if one of `alternatives`
// has a lower merit than the point reached, solves again from the lowest of them and returns
// the better result (multi-start by screening: a guard against the local minima of
// piecewise-smooth rule predictors; the counts in the summary are both solves'). Never throws;
// ignores settings.hessian and settings.warm_start (it always uses the Gauss–Newton model, and
// every start is a warm start).
MoveSolution SolveBySqp(const MoveProblem& problem, const Eigen::VectorXd& x0,
                        const std::vector<Eigen::VectorXd>& alternatives,
                        const SolverSettings& settings) noexcept;

}  // namespace fmpc::internal

#endif  // FMPC_CORE_NMPC_INTERNAL_SQP_SOLVER_H_
