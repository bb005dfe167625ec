// The NMPC problem of eq. 4 (with eq. 7's bias correction), apart from any solver.
//
// At sample k, with u_{k−1} the last applied input and ŷ from a fmpc::Predictor:
//
//   min over Δu_k … Δu_{k+Nc−1} (and slacks ε ≥ 0)
//       Σ_{i=1..N0} Σ_r Q_r (ŷ_{k+i,r} + b_{k+i,r} − y_{s,k+i,r})²     tracking (eq. 4)
//     + Σ_{j=0..Nc−1} Σ_c R_c Δu_{k+j,c}²                                move suppression
//     + Σ_r (w1_r ε_r + w2_r ε_r²)                                       soft output limits
//   subject to
//     u_{k+j} = u_{k−1} + Σ_{l≤j} Δu_{k+l}      j < Nc;  u_{k+j} = u_{k+Nc−1} for j ≥ Nc (held)
//     u_min ≤ u_{k+j} ≤ u_max                    (hard; see "reachability" below)
//     |Δu_{k+j}| ≤ Δu_max                        (hard; the first move is relative to u_{k−1})
//     y_min_r − ε_r ≤ ŷ_{k+i,r} + b_{k+i,r} ≤ y_max_r + ε_r   every i (soft: one slack/output)
//
// Q = I, R = 0, Nc = N0, no limits and b = 0 reproduce the paper's φ_i. The bias b (ny × N0,
// one column per step; b_{k+i} below) is zero for DisturbanceModel::kNone, ȳ_k − ŷ_{k|k−1} in
// every column for kBias (eq. 7), and ȳ_k − ŷ_{k|k−i} in column i for kStepBias; fmpc::Nmpc
// computes it.
//
// Reachability: if u_{k−1} lies outside [u_min, u_max] (the bounds were tightened, or an
// operator moved the valve), no first move can both respect the rate limit and land inside the
// bounds. The bounds of step j are then widened to what a full-rate ramp can reach,
// [min(u_min, u_{k−1} + (j+1)Δu_max), max(u_max, u_{k−1} − (j+1)Δu_max)], so the problem stays
// feasible and the plan returns to the bounds as fast as the rate limits allow. Rate limits are
// never relaxed (they model the actuator).
//
// Units: engineering units throughout (the tags' own units); weights are per squared unit.
// Decision vector x = [Δu_k (nu) … Δu_{k+Nc−1} (nu) | ε (one per output with a finite limit)].
//
// Thread-safety: NmpcOptions and NmpcRequest are values. MoveProblem holds a pointer to the
// predictor (not owned; it must outlive the problem) and is immutable after Create: its const
// methods may be called from several threads if the predictor's Predict may.
#ifndef FMPC_CORE_NMPC_PROBLEM_H_
#define FMPC_CORE_NMPC_PROBLEM_H_

#include <Eigen/Core>
#include <chrono>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/nmpc/predictor.h"

namespace fmpc {

// Longest prediction horizon N0 accepted (samples).
inline constexpr int kMaxHorizon = 200;

// How unmeasured disturbances enter the predictions.
enum class DisturbanceModel {
  // The predictor already starts from the measured y_k (incremental rules R2, χ{S}).
  kNone,
  // Eq. 7: add the constant b = ȳ_k − ŷ_{k|k−1} to every predicted step, where ŷ_{k|k−1} is the
  // one-step prediction made from the previous call's history and the input actually applied.
  // With a predictor that restarts from the measured y_k this shrinks, but does not remove, a
  // steady-state offset (steps 2…N0 still follow the model's undisturbed dynamics).
  kBias,
  // Beyond the paper: step i gets its own b_i = ȳ_k − ŷ_{k|k−i}, the error of the i-step
  // prediction made i calls ago with the inputs actually applied since (b_1 is eq. 7's b). At a
  // steady state every b_i makes the held-input prediction equal ȳ_k, so constant disturbances
  // leave no offset. Costs up to N0 extra predictions per call; steps beyond the stored past
  // use the longest b available.
  kStepBias,
  // Offset-free estimation before prediction (an output-disturbance observer in the manner of
  // Muske & Badgwell 2002): the predictor runs on its own estimate of the output window, not on
  // the raw measurements, and a disturbance estimate d is added to every predicted step. Each
  // call, with e = ȳ_k − ŷ_{k|k−1} − d_{k−1} (ŷ_{k|k−1} predicted from the previous estimated
  // window and the input applied):
  //   ŷ_k = ŷ_{k|k−1} + L_x e        (ObserverGains::state)
  //   d_k = d_{k−1} + L_d e          (ObserverGains::disturbance)
  // Measurement noise reaches the prediction only through these gains, and at a steady state
  // e → 0, so a constant disturbance or model error leaves no offset. A history that does not
  // continue the previous call's restarts the estimate from the measurements with d = 0.
  kObserver,
};

// Gains of DisturbanceModel::kObserver: state in [0, 1], disturbance in (0, 1], their sum ≤ 1.
// The defaults are measured (docs/CONTROL.md): a small state gain keeps the model's own window
// nearly a parallel simulation, so noise barely enters it, and the disturbance estimate absorbs
// the rest with a time constant of about ten samples.
struct ObserverGains {
  double state = 0.05;
  double disturbance = 0.1;
};

// Soft output limits (one slack per limited output, shared by all steps of the horizon).
// Empty vectors mean "no limit"; ±infinity in an element means "no limit on that output".
struct SoftOutputLimits {
  Eigen::VectorXd y_min;             // ny, engineering units
  Eigen::VectorXd y_max;             // ny, engineering units
  Eigen::VectorXd linear_weight;     // ny, ≥ 0, per unit of slack; empty → 0
  Eigen::VectorXd quadratic_weight;  // ny, ≥ 0, per squared unit of slack; empty → 1e3
};

// What the second rung of the fallback ladder changes (docs/DESIGN.md §6, docs/NMPC.md).
struct RelaxedSolveOptions {
  bool enabled = true;
  // The relaxed problem uses min(Nc, control_horizon) moves: fewer unknowns, a better-posed
  // problem, usually enough to get a sensible first move.
  int control_horizon = 1;
  // R_relaxed = max(R, move_weight_floor) · move_weight_factor (damps an ill-posed problem).
  double move_weight_factor = 10.0;
  double move_weight_floor = 1e-6;
  int max_iterations = 30;
  double tolerance = 1e-5;
};

// The Hessian Ipopt works with. Both need only the predictor's first derivatives.
enum class HessianApproximation {
  // Gauss–Newton (the default): 2 Gᵀ Q G + 2 R (+ 2 w2 on the slacks), G = dŷ/dΔu, constraint
  // curvature ignored; passed to Ipopt as its "exact" Hessian. Exact for linear predictors
  // without soft limits (one Newton step), a few iterations on smooth nonlinear ones, where
  // limited-memory needs tens, and every Ipopt 3.11.9 iteration has a fixed CPU cost
  // (docs/NMPC.md §4, §6).
  kGaussNewton,
  // Ipopt's limited-memory quasi-Newton (hessian_approximation limited-memory); kept for
  // comparison and for predictors whose Jacobian is too rough for Gauss–Newton to make progress
  // (docs/DESIGN.md §6).
  kLimitedMemory,
};

// The solver of rungs 1 and 2 (docs/NMPC.md, "Solvers").
enum class MoveSolver {
  // Ipopt 3.11.9 (interior point, MUMPS): the solver of record for the general problem. Its
  // fixed cost per iteration is about half a millisecond on this project's machines.
  kIpopt,
  // Sequential quadratic programming on the Gauss–Newton model with a dense dual active-set QP
  // per iteration (core/nmpc/internal/sqp_solver.h): the same problem and optimum for the move
  // problems NMPC poses, at microseconds per iteration. Uses the Gauss–Newton Hessian only.
  kSqp,
  // kSqp when the predictor is smooth (Predictor::IsSmooth: the ARX, the local model network,
  // the physical model), kIpopt for the rule predictors, whose kinks Ipopt's interior path
  // handles better (measured on the paper's figures, docs/NMPC.md §4). The server's default.
  kAuto,
};

struct NmpcOptions {
  int horizon = 10;               // N0, prediction horizon in samples, [1, kMaxHorizon]
  int control_horizon = 10;       // Nc, moves planned, [1, N0]; inputs are held after Nc
  Eigen::VectorXd output_weight;  // Q (diagonal), ny, finite ≥ 0; empty → ones (the paper)
  Eigen::VectorXd move_weight;    // R (diagonal), nu, finite ≥ 0; empty → zeros (the paper)
  Eigen::VectorXd u_min;          // nu, may be −inf; empty → unbounded
  Eigen::VectorXd u_max;          // nu, may be +inf; empty → unbounded
  Eigen::VectorXd du_max;         // nu, > 0 or +inf, per sample; empty → unlimited
  SoftOutputLimits soft_limits;
  DisturbanceModel disturbance = DisturbanceModel::kNone;
  ObserverGains observer;  // for kObserver

  // Full solve (rung 1).
  MoveSolver solver = MoveSolver::kIpopt;
  HessianApproximation hessian = HessianApproximation::kGaussNewton;
  // Ipopt's max_iter, tol (scaled NLP) and acceptable_tol; for the SQP the iteration cap and the
  // relative predicted decrease at which it stops (docs/NMPC.md §4).
  int max_iterations = 100;            // [1, 10000]
  double tolerance = 1e-8;             // (0, 1)
  double acceptable_tolerance = 1e-6;  // ≥ tolerance
  // Both solves stop at their best point once, over this many iterations, its merit has
  // not improved by more than tolerance·max(1, |merit|) and Ipopt's dual infeasibility has not
  // halved, [0, 10000], 0 = never. A rule predictor's kinks can keep inf_du above tol at a point
  // Ipopt reached early: on a served first-order model the best merit was final at iteration 21
  // of a solve that ran to its cap of 100 (the next call failed in restoration after 68).
  // 20, not 10: on the Fig. 7 loop through the server 10 cost 6 % of IAE (0.596 → 0.631) for
  // 71 % less solver CPU, 20 costs 1 % (0.603) for 48 % less (docs/NMPC.md §4).
  int stall_iterations = 20;
  // Wall-time budget of one OptimizeMove, seconds, (0, 3600]; a request deadline can shorten
  // it. The full solve may use full_solve_time_fraction of it, the relaxed solve the rest.
  double time_budget_s = 0.5;
  double full_solve_time_fraction = 0.7;  // (0, 1]
  RelaxedSolveOptions relaxed;

  // Multi-start by screening, a guard against the local minima of piecewise-smooth rule
  // predictors: after the ladder, the merit of simple plans — every input ramping at a·Δu_max
  // for the Nc moves, and a·Δu_max for the first move then held, a ∈ {±1, ±0.5, 0} — is
  // compared with the returned plan's, and the best one's first move is applied. Costs 9
  // predictions per call; needs finite du_max (otherwise it is skipped). The warm start of the
  // next call stays the solver's plan. With MoveSolver::kSqp the solver itself compares these
  // ramps with the point it reached and solves again from the best (always, whatever this flag
  // says), so the screening after the ladder is skipped.
  bool screen_ramps = false;

  // Checks every field against the predictor's dimensions. INVALID_ARGUMENT names the field:
  // "horizon: must be in [1, 200], got 0".
  absl::Status Validate(int ny, int nu) const;
};

// One call's data at sample k.
struct NmpcRequest {
  History history;           // as fmpc::Predictor documents (oldest first, last column y_k)
  Eigen::MatrixXd setpoint;  // ny × N0 (column i is y_s at k+1+i), or ny × 1 (held)
  // u_{k−1}, the input applied last (nu). Empty → the last column of history.u (which then must
  // have at least one column).
  Eigen::VectorXd last_input;
  // The call must return by then (a server passes its RPC deadline); the options' time budget
  // applies as well, whichever is earlier.
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
};

// The problem of eq. 4 at one sample, ready for a solver: bounds, objective, gradient,
// constraints and their Jacobian, with exact first derivatives from Predictor::Predict's
// Jacobian (chain rule through the Δu → u map and the hold after Nc).
class MoveProblem {
 public:
  // Overrides used by the relaxed rung.
  struct Variant {
    int control_horizon = 0;      // 0 → options.control_horizon
    Eigen::VectorXd move_weight;  // empty → options' (with defaults)
  };

  // What one evaluation returns. Derivative fields are filled only when requested.
  struct Evaluation {
    double objective = 0.0;  // the NLP objective at x (with the slack variables as given)
    // The plan's true cost: the objective with each slack replaced by the smallest slack that
    // satisfies the soft limits; what "best point found" compares.
    double merit = 0.0;
    // Those smallest slacks, one per slack variable (what x's slacks would be at the merit).
    Eigen::VectorXd minimal_slack;
    // max |dŷ/dΔu| over the horizon (with derivatives only): 0 on a plateau of the predictor,
    // where no derivative-based step can see a descent.
    double max_sensitivity = 0.0;
    Eigen::VectorXd constraints;  // num_constraints()
    Eigen::MatrixXd prediction;   // ny × N0, ŷ + b (engineering units)
    PredictionQuality quality;
    Eigen::VectorXd gradient;             // num_variables()
    Eigen::MatrixXd constraint_jacobian;  // num_constraints() × num_variables(), dense
    // The Gauss–Newton Hessian of the objective (see HessianApproximation), symmetric
    // num_variables() × num_variables().
    Eigen::MatrixXd gauss_newton_hessian;
  };

  // `bias`: empty (zero), ny × 1 (every step) or ny × N0. Errors: INVALID_ARGUMENT for options
  // that fail Validate, or a request or bias whose sizes do not match (the message names the
  // field), or a non-finite value.
  static absl::StatusOr<MoveProblem> Create(const Predictor& predictor, const NmpcOptions& options,
                                            const NmpcRequest& request, const Eigen::MatrixXd& bias,
                                            const Variant& variant);
  static absl::StatusOr<MoveProblem> Create(const Predictor& predictor, const NmpcOptions& options,
                                            const NmpcRequest& request,
                                            const Eigen::MatrixXd& bias) {
    return Create(predictor, options, request, bias, Variant());
  }

  int ny() const { return ny_; }
  int nu() const { return nu_; }
  int horizon() const { return n0_; }
  int control_horizon() const { return nc_; }
  int num_moves() const { return nu_ * nc_; }
  int num_slacks() const { return static_cast<int>(slack_output_.size()); }
  int num_variables() const { return num_moves() + num_slacks(); }
  // nu·Nc input-bound rows (row nu·j + c is u_{k+j}[c]), then for each step i and each output
  // with a finite y_max the row ŷ + b − ε ≤ y_max, then likewise ŷ + b + ε ≥ y_min.
  int num_constraints() const;
  // Rows of the input-bound block whose Jacobian is constant (0/1, lower block-triangular).
  int num_input_rows() const { return nu_ * nc_; }
  // For a soft-limit row: the output r and the step i it constrains, and its slack index.
  struct SoftRow {
    int step;
    int output;
    int slack;
    bool upper;
  };
  const std::vector<SoftRow>& soft_rows() const { return soft_rows_; }

  // Bounds on x (rate limits, ε ≥ 0) and on the constraints (±infinity where unbounded).
  void Bounds(Eigen::VectorXd* x_lo, Eigen::VectorXd* x_hi, Eigen::VectorXd* g_lo,
              Eigen::VectorXd* g_hi) const;

  // The input plan u_k … u_{k+N0−1} (nu × N0) that the moves in x produce.
  Eigen::MatrixXd Plan(const Eigen::VectorXd& x) const;
  // Decision vector whose moves reproduce `plan` (nu × N0) as closely as the first Nc moves can;
  // slacks are zero. Used for warm starts.
  Eigen::VectorXd MovesFromPlan(const Eigen::MatrixXd& plan) const;

  // Evaluates the objective, constraints and (if with_derivatives) their derivatives.
  // Errors: whatever Predict returns, and INTERNAL if it returned non-finite values.
  absl::Status Evaluate(const Eigen::VectorXd& x, bool with_derivatives,
                        Evaluation* evaluation) const;

  // As Evaluate with derivatives, but dŷ/dΔu by central differences of the predictions with
  // `step` (one entry per move, > 0): the model of the prediction at the scale of the step,
  // which sees past a plateau or a kink smaller than it. Costs 2·num_moves() + 1 predictions.
  absl::Status EvaluateSecant(const Eigen::VectorXd& x, const Eigen::VectorXd& step,
                              Evaluation* evaluation) const;

  // True if x satisfies the hard constraints (rates and input bounds) within `tolerance`
  // (absolute, scaled by max(1, |bound|)).
  bool IsHardFeasible(const Eigen::VectorXd& x, double tolerance) const;
  // The hard-feasible point nearest x in the sequential sense: each planned input is clipped
  // into its bounds and into the rate band around the previous one; slacks are clipped at 0.
  Eigen::VectorXd Project(const Eigen::VectorXd& x) const;

  const Eigen::VectorXd& last_input() const { return u_prev_; }

 private:
  MoveProblem() = default;
  // Create's steps: the request checked and taken (history, u_{k−1}, set points, bias); the
  // input bounds of every move; the slacks and rows of the soft output limits; the plan's
  // dependence on the moves.
  absl::Status TakeRequest(const NmpcRequest& request, const Eigen::MatrixXd& bias);
  void SetInputBounds(const NmpcOptions& options, const Variant& variant);
  void SetSoftLimits(const SoftOutputLimits& limits);
  void SetMoveDirections();
  // The derivative fields of `evaluation` (its prediction already filled at x) from
  // g = dŷ/dΔu (ny·N0 × num_moves(), rows step-major as the predictor's Jacobian).
  void FillDerivatives(const Eigen::VectorXd& x, const Eigen::MatrixXd& g,
                       Evaluation* evaluation) const;

  const Predictor* predictor_ = nullptr;
  int ny_ = 0;
  int nu_ = 0;
  int n0_ = 0;
  int nc_ = 0;
  History history_;
  Eigen::VectorXd u_prev_;
  Eigen::MatrixXd setpoint_;  // ny × N0
  Eigen::MatrixXd bias_;      // ny × N0
  Eigen::VectorXd q_;         // ny
  Eigen::VectorXd r_;         // nu
  Eigen::VectorXd du_max_;    // nu (+inf if unlimited)
  Eigen::MatrixXd u_lo_;      // nu × Nc, reachability-widened
  Eigen::MatrixXd u_hi_;      // nu × Nc
  Eigen::VectorXd y_min_;     // ny (±inf if none)
  Eigen::VectorXd y_max_;
  std::vector<int> slack_output_;  // slack index → output
  Eigen::VectorXd w1_;             // per slack
  Eigen::VectorXd w2_;             // per slack
  std::vector<SoftRow> soft_rows_;
  Eigen::MatrixXd move_directions_;  // (nu·N0) × num_moves(): d plan / d moves
};

}  // namespace fmpc

#endif  // FMPC_CORE_NMPC_PROBLEM_H_
