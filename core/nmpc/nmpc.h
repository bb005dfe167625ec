// The nonlinear model predictive controller (eq. 4, 7; docs/DESIGN.md §6). Start here.
//
// Nmpc decides the move u_k at each sample from a fmpc::Predictor: it builds the MoveProblem of
// problem.h, solves it with Ipopt or the SQP solver (NmpcOptions::solver; exact first derivatives
// along the moves from the predictor, a Gauss–Newton Hessian by default, warm start from the
// previous plan shifted by one step, iteration and wall-time caps, the stall stop) and walks a
// fallback ladder so that a move is always returned:
//
//   rung 1  kFullSolve       the problem as configured
//   rung 2  kRelaxedSolve    min(Nc, relaxed.control_horizon) moves, heavier move suppression,
//                            looser tolerance, fewer iterations, the remaining time
//   rung 3  kShiftedPlan     the last solved plan, shifted by one step per call (at most N0−1
//                            times), clipped onto the bounds and rates around u_{k−1}
//   rung 4  kHoldLastInput   u_{k−1}, clipped onto the bounds (moving toward them at full rate)
//
// With NmpcOptions::screen_ramps, simple ramp plans are screened after the ladder and replace
// its plan when their merit is lower (NmpcResult::screened).
//
// Every returned move satisfies |u_k − u_{k−1}| ≤ Δu_max and u_min ≤ u_k ≤ u_max, except that
// when u_{k−1} itself is outside the bounds by more than one rate step, u_k moves toward them
// at full rate (see "Reachability" in problem.h).
//
// State kept between calls (one Nmpc per control loop): the last plan (warm start, rung 3), for
// DisturbanceModel::kObserver the estimated output window and disturbance, and,
// for DisturbanceModel::kBias / kStepBias, the past histories (up to N0) and the inputs applied
// after them, from which ŷ_{k|k−i} is recomputed with the inputs actually applied (so an
// operator override does not corrupt the bias). If the new history does not continue the
// previous one (a gap, a reset), the stored past is dropped and the bias restarts at zero.
//
// Thread-safety: an Nmpc is not thread-safe (it keeps state); call it from one thread at a time.
// Ipopt 3.11.9 with MUMPS is not thread-safe either: in a process with more than one caller,
// run every OptimizeMove on fmpc::SolverThread (solver_thread.h). As a safety net the Ipopt call
// itself is serialized on a process-wide mutex.
//
// Ownership: the predictor is not owned and must outlive the Nmpc; its Predict must be callable
// from the solving thread.
#ifndef FMPC_CORE_NMPC_NMPC_H_
#define FMPC_CORE_NMPC_NMPC_H_

#include <Eigen/Core>
#include <chrono>
#include <deque>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/nmpc/predictor.h"
#include "core/nmpc/problem.h"
#include "core/nmpc/solve_summary.h"

namespace fmpc {
namespace internal {
class IpoptSession;
struct MoveSolution;
struct SolverSettings;
}  // namespace internal

enum class Rung {
  kFullSolve = 1,
  kRelaxedSolve = 2,
  kShiftedPlan = 3,
  kHoldLastInput = 4,
};

// "full_solve", "relaxed_solve", "shifted_plan", "hold_last_input".
const char* RungName(Rung rung);

struct NmpcResult {
  Eigen::VectorXd move;  // u_k (nu), engineering units: apply this
  Rung rung = Rung::kHoldLastInput;
  // Why the ladder went past rung 1 (empty for kFullSolve).
  std::string fallback_reason;
  Eigen::MatrixXd plan;  // nu × N0, u_k … u_{k+N0−1}; the move is its first column
  // ny × N0, ŷ_{k+1} … ŷ_{k+N0} for the plan, bias included. Empty if the predictor could not
  // be evaluated (rungs 3–4 after a predictor failure).
  Eigen::MatrixXd prediction;
  PredictionQuality quality;
  Eigen::MatrixXd bias;   // ny × N0, the correction added to each step (zero for kNone)
  Eigen::VectorXd slack;  // per output with a soft limit (ny entries, 0 where unlimited)
  // Merit (objective with minimal slacks) of the returned plan; +inf if not evaluable.
  double objective = 0.0;
  // True when NmpcOptions::screen_ramps replaced the ladder's plan by a screened ramp (the
  // rung then says where the ladder ended; plan, prediction and objective are the ramp's).
  bool screened = false;
  SolveSummary full_solve;     // rung 1 (kNotRun only if the request was rejected)
  SolveSummary relaxed_solve;  // rung 2 (kNotRun if rung 1 was usable or rung 2 is disabled)
  double wall_time_s = 0.0;    // whole call
};

class Nmpc {
 public:
  // Errors: INVALID_ARGUMENT if the options fail NmpcOptions::Validate against the predictor's
  // ny and nu (the message names the field). MoveSolver::kAuto is resolved here, from the
  // predictor: options() then names the solver in use.
  static absl::StatusOr<std::unique_ptr<Nmpc>> Create(const Predictor* predictor,
                                                      NmpcOptions options);

  ~Nmpc();
  Nmpc(const Nmpc&) = delete;
  Nmpc& operator=(const Nmpc&) = delete;

  // Decides u_k. Errors (no move): INVALID_ARGUMENT for a malformed request (sizes, non-finite
  // values; the message names the field). Numerical trouble is never an error: the ladder
  // answers and NmpcResult::rung says which rung did.
  absl::StatusOr<NmpcResult> OptimizeMove(const NmpcRequest& request);

  // Forgets the plan and the bias state (e.g. after the loop was in manual).
  void Reset();

  const NmpcOptions& options() const { return options_; }
  const Predictor& predictor() const { return *predictor_; }

 private:
  Nmpc(const Predictor* predictor, NmpcOptions options);

  Eigen::MatrixXd ComputeBias(const NmpcRequest& request, const Eigen::VectorXd& u_prev,
                              std::string* note);
  // DisturbanceModel::kObserver: advances the estimate with the new measurements, replaces the
  // request's output window by the estimated one and returns d over the horizon (ny × N0).
  Eigen::MatrixXd Observe(const Eigen::VectorXd& u_prev, NmpcRequest* request, std::string* note);
  // Rung 1 or 2 with the configured solver (Ipopt in `session`, or SQP).
  internal::MoveSolution Solve(internal::IpoptSession* session, const MoveProblem& problem,
                               const Eigen::VectorXd& x0, const internal::SolverSettings& settings);
  // Rung 2 (NmpcOptions::relaxed) from the shifted plan `warm`, within `deadline`; true when it
  // produced the result's plan. Errors: as MoveProblem::Create.
  absl::StatusOr<bool> SolveRelaxed(const NmpcRequest& request,
                                    const std::optional<Eigen::MatrixXd>& warm,
                                    std::chrono::steady_clock::time_point deadline,
                                    internal::SolverSettings settings, NmpcResult* result);
  // Fills a result from a solved (rung 1 or 2) point; false if the plan cannot be evaluated.
  bool AcceptSolution(const MoveProblem& problem, const Eigen::VectorXd& x, Rung rung,
                      NmpcResult* result);
  void FallBack(const NmpcRequest& request, const Eigen::VectorXd& u_prev,
                const Eigen::MatrixXd& bias, NmpcResult* result);
  // NmpcOptions::screen_ramps over `problem` (the full solve's); may replace the result's plan.
  void ScreenRamps(const MoveProblem& problem, NmpcResult* result) const;

  const Predictor* predictor_;
  NmpcOptions options_;
  // One Ipopt application per rung, kept across calls (ReOptimizeTNLP; see ipopt_solver.h).
  std::unique_ptr<internal::IpoptSession> full_session_;
  std::unique_ptr<internal::IpoptSession> relaxed_session_;
  std::optional<Eigen::MatrixXd> last_plan_;  // nu × N0, the plan answered last
  int plan_age_ = 0;                          // calls since last_plan_ was solved
  // For the bias: past histories, newest first (H_{k−1}, H_{k−2}, …), and the input applied
  // right after each (applied_[i] follows past_[i + 1]; the newest one's is the next call's
  // u_{k−1}), so that ŷ_{k|k−i} can be recomputed. At most N0 kept.
  std::deque<History> past_;
  std::deque<Eigen::VectorXd> applied_;
  Eigen::MatrixXd last_bias_;
  // For the observer: the last measured history, its estimated output window and d.
  std::optional<History> observed_;
  Eigen::MatrixXd estimated_y_;
  Eigen::VectorXd disturbance_;
};

}  // namespace fmpc

#endif  // FMPC_CORE_NMPC_NMPC_H_
