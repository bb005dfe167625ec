// What a solver of the move problem is given and returns, shared by the Ipopt solver
// (ipopt_solver.h) and the SQP solver (sqp_solver.h). Private to core/nmpc.
//
// Thread-safety: value types.
#ifndef FMPC_CORE_NMPC_INTERNAL_MOVE_SOLVER_H_
#define FMPC_CORE_NMPC_INTERNAL_MOVE_SOLVER_H_

#include <Eigen/Core>
#include <chrono>

#include "core/nmpc/problem.h"
#include "core/nmpc/solve_summary.h"

namespace fmpc::internal {

struct SolverSettings {
  int max_iterations = 100;
  double tolerance = 1e-8;
  double acceptable_tolerance = 1e-6;
  HessianApproximation hessian = HessianApproximation::kGaussNewton;
  // x0 is the previous plan shifted (near the answer): Ipopt starts with a small barrier
  // parameter.
  bool warm_start = false;
  // Stop at the best point once, over this many iterations, its merit has gained no more than
  // tolerance·max(1, |merit|) and (Ipopt) inf_du has not halved (0 = never):
  // SolveTermination::kStalled.
  int stall_iterations = 0;
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
};

struct MoveSolution {
  SolveSummary summary;
  // The returned point, projected onto the hard constraints (MoveProblem::Project). Meaningful
  // only if IsUsable(summary.termination).
  Eigen::VectorXd x;
};

}  // namespace fmpc::internal

#endif  // FMPC_CORE_NMPC_INTERNAL_MOVE_SOLVER_H_
