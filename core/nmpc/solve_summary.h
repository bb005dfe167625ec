// What one solve of the move problem reports, by Ipopt or the SQP solver ("options in, summary
// out"; docs/NMPC.md §4 says how each solver reaches each termination).
//
// Thread-safety: value types.
#ifndef FMPC_CORE_NMPC_SOLVE_SUMMARY_H_
#define FMPC_CORE_NMPC_SOLVE_SUMMARY_H_

#include <string>

namespace fmpc {

enum class SolveTermination {
  // The solve did not run (e.g. the relaxed rung when the full solve succeeded). Not usable.
  kNotRun,
  // The solver met tol (or acceptable_tol, or stopped at a tiny step at a stationary point).
  // Usable:
  // the point is the solver's final iterate, projected onto the hard constraints.
  kConverged,
  // max_iterations reached. Usable: the point is the best hard-feasible point evaluated (lowest
  // merit, see MoveProblem::Evaluation), which need not be stationary. Reported only when such a
  // point exists; otherwise the termination is kFailed.
  kIterationLimit,
  // The wall-time budget or the request deadline passed (checked once per iteration, so a
  // solve can overrun by one iteration). Usable, as kIterationLimit.
  kTimeLimit,
  // No progress for stall_iterations consecutive iterations (NmpcOptions; for the SQP also a line
  // search that finds no decrease): the best merit
  // gained no more than the tolerance and the dual infeasibility did not halve. Seen where a rule
  // predictor's kinks keep the
  // dual infeasibility above tol forever, so Ipopt would spend its whole iteration cap (or fail
  // in restoration) at a point it already had. Usable, as kIterationLimit.
  kStalled,
  // Anything else: infeasible, evaluation errors (the predictor failed or returned NaN),
  // restoration failure, or a limit hit before any hard-feasible point. Not usable.
  kFailed,
};

// "converged", "iteration_limit", ...
const char* SolveTerminationName(SolveTermination t);

// True for kConverged, kIterationLimit, kTimeLimit and kStalled.
inline bool IsUsable(SolveTermination t) {
  return t == SolveTermination::kConverged || t == SolveTermination::kIterationLimit ||
         t == SolveTermination::kTimeLimit || t == SolveTermination::kStalled;
}

struct SolveSummary {
  SolveTermination termination = SolveTermination::kNotRun;
  // Human-readable: the solver's status name and, if an evaluation failed, the first reason kept
  // from the predictor ("predictor: ...").
  std::string message;
  int ipopt_status = 0;          // Ipopt::SolverReturn value, for diagnostics only (0 for SQP)
  int iterations = 0;            // solver iterations
  int function_evaluations = 0;  // predictions without Jacobian
  int gradient_evaluations = 0;  // predictions with Jacobian
  double wall_time_s = 0.0;
  // Merit of the returned point (objective with the minimal slacks); +inf if none. With the
  // iteration counts this is what a bench compares across predictors and t-norms.
  double objective = 0.0;
  int num_variables = 0;
  int num_constraints = 0;
};

}  // namespace fmpc

#endif  // FMPC_CORE_NMPC_SOLVE_SUMMARY_H_
