#include "core/nmpc/nmpc.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/nmpc/internal/ipopt_solver.h"
#include "core/nmpc/internal/sqp_solver.h"

namespace fmpc {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kInf = std::numeric_limits<double>::infinity();

Eigen::VectorXd OrDefault(const Eigen::VectorXd& v, Eigen::Index size, double value) {
  return v.size() == 0 ? Eigen::VectorXd::Constant(size, value) : v;
}

// The plan clipped, column by column, into the bounds and the rate band around the previous
// input; bounds that u_prev cannot reach in time are widened as in MoveProblem (reachability).
Eigen::MatrixXd ClipPlan(const Eigen::MatrixXd& plan, const Eigen::VectorXd& u_prev,
                         const NmpcOptions& o) {
  const Eigen::Index nu = u_prev.size();
  const Eigen::VectorXd u_min = OrDefault(o.u_min, nu, -kInf);
  const Eigen::VectorXd u_max = OrDefault(o.u_max, nu, kInf);
  const Eigen::VectorXd du_max = OrDefault(o.du_max, nu, kInf);
  Eigen::MatrixXd out(plan.rows(), plan.cols());
  Eigen::VectorXd u = u_prev;
  for (Eigen::Index j = 0; j < plan.cols(); ++j) {
    for (Eigen::Index c = 0; c < nu; ++c) {
      double lo = std::max(u_min[c], u[c] - du_max[c]);
      double hi = std::min(u_max[c], u[c] + du_max[c]);
      if (lo > hi) {  // u is outside the bounds by more than a rate step: ramp toward them
        lo = hi = u[c] < u_min[c] ? u[c] + du_max[c] : u[c] - du_max[c];
      }
      const double target = std::isfinite(plan(c, j)) ? plan(c, j) : u[c];
      u[c] = std::clamp(target, lo, hi);
    }
    out.col(j) = u;
  }
  return out;
}

bool SameMatrix(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  if (a.rows() != b.rows() || a.cols() != b.cols()) return false;
  for (Eigen::Index j = 0; j < a.cols(); ++j) {
    for (Eigen::Index i = 0; i < a.rows(); ++i) {
      if (std::abs(a(i, j) - b(i, j)) > 1e-12 * std::max(1.0, std::abs(a(i, j)))) return false;
    }
  }
  return true;
}

// The plan shifted one step forward, its last column held.
Eigen::MatrixXd Shift(const Eigen::MatrixXd& plan) {
  Eigen::MatrixXd out(plan.rows(), plan.cols());
  if (plan.cols() > 1) out.leftCols(plan.cols() - 1) = plan.rightCols(plan.cols() - 1);
  out.col(plan.cols() - 1) = plan.col(plan.cols() - 1);
  return out;
}

std::string Describe(const char* rung, const SolveSummary& s) {
  return absl::StrCat(rung, ": ", SolveTerminationName(s.termination), " (", s.message, ")");
}

// The ramp plans of NmpcOptions::screen_ramps: every input at a·Δu_max for the Nc moves, or for
// the first move then held, a ∈ {±1, ±0.5, 0}, projected onto the hard constraints. Empty when
// a rate limit is infinite.
std::vector<Eigen::VectorXd> RampPlans(const MoveProblem& problem, const Eigen::VectorXd& du_max) {
  std::vector<Eigen::VectorXd> plans;
  if (!du_max.allFinite()) return plans;
  const int nu = problem.nu();
  const int nc = problem.control_horizon();
  for (double a : {-1.0, -0.5, 0.0, 0.5, 1.0}) {
    for (bool held : {false, true}) {
      if (held && (a == 0.0 || nc == 1)) continue;
      Eigen::VectorXd x = Eigen::VectorXd::Zero(problem.num_variables());
      for (int j = 0; j < (held ? 1 : nc); ++j) x.segment(Eigen::Index{nu} * j, nu) = a * du_max;
      plans.push_back(problem.Project(x));
    }
  }
  return plans;
}

// The slack the plan's predictions (ny × N0, may be empty) need, per output (0 where none).
Eigen::VectorXd NeededSlack(const SoftOutputLimits& limits, int ny,
                            const Eigen::MatrixXd& prediction) {
  Eigen::VectorXd slack = Eigen::VectorXd::Zero(ny);
  if (prediction.size() == 0) return slack;
  const Eigen::VectorXd y_min = OrDefault(limits.y_min, ny, -kInf);
  const Eigen::VectorXd y_max = OrDefault(limits.y_max, ny, kInf);
  for (int r = 0; r < ny; ++r) {
    const double over = prediction.row(r).maxCoeff() - y_max[r];
    const double under = y_min[r] - prediction.row(r).minCoeff();
    slack[r] = std::max({0.0, over, under});
  }
  return slack;
}

}  // namespace

const char* RungName(Rung rung) {
  switch (rung) {
    case Rung::kFullSolve:
      return "full_solve";
    case Rung::kRelaxedSolve:
      return "relaxed_solve";
    case Rung::kShiftedPlan:
      return "shifted_plan";
    case Rung::kHoldLastInput:
      return "hold_last_input";
  }
  return "unknown";
}

absl::StatusOr<std::unique_ptr<Nmpc>> Nmpc::Create(const Predictor* predictor,
                                                   NmpcOptions options) {
  if (predictor == nullptr) return absl::InvalidArgumentError("predictor: must not be null");
  if (options.solver == MoveSolver::kAuto) {
    options.solver = predictor->IsSmooth() ? MoveSolver::kSqp : MoveSolver::kIpopt;
  }
  FMPC_RETURN_IF_ERROR(options.Validate(predictor->ny(), predictor->nu()));
  return std::unique_ptr<Nmpc>(new Nmpc(predictor, std::move(options)));
}

Nmpc::Nmpc(const Predictor* predictor, NmpcOptions options)
    : predictor_(predictor),
      options_(std::move(options)),
      full_session_(std::make_unique<internal::IpoptSession>()),
      relaxed_session_(std::make_unique<internal::IpoptSession>()) {}

Nmpc::~Nmpc() = default;

void Nmpc::Reset() {
  last_plan_.reset();
  observed_.reset();
  plan_age_ = 0;
  past_.clear();
  applied_.clear();
  last_bias_.resize(0, 0);
}

namespace {

// Whether `now` is `prev` advanced by exactly one sample.
bool Continues(const History& prev, const History& now) {
  const Eigen::Index n = now.y.cols() - 1;
  const Eigen::Index m = now.u.cols();
  return prev.y.cols() == now.y.cols() && prev.u.cols() == m &&
         SameMatrix(prev.y.rightCols(n), now.y.leftCols(n)) &&
         (m == 0 || SameMatrix(prev.u.rightCols(m - 1), now.u.leftCols(m - 1)));
}

}  // namespace

Eigen::MatrixXd Nmpc::Observe(const Eigen::VectorXd& u_prev, NmpcRequest* request,
                              std::string* note) {
  const int ny = predictor_->ny();
  const History measured = request->history;
  const Eigen::VectorXd y_k = measured.y.col(measured.y.cols() - 1);
  bool advanced = false;
  if (observed_.has_value() && Continues(*observed_, measured)) {
    History estimate{estimated_y_, observed_->u};
    Eigen::MatrixXd one;
    const absl::Status st = predictor_->Predict(estimate, u_prev, &one, nullptr, nullptr);
    if (st.ok() && one.rows() == ny && one.cols() == 1 && one.allFinite()) {
      const Eigen::VectorXd e = y_k - one.col(0) - disturbance_;
      Eigen::MatrixXd y(ny, measured.y.cols());
      y.leftCols(y.cols() - 1) = estimated_y_.rightCols(y.cols() - 1);
      y.col(y.cols() - 1) = one.col(0) + options_.observer.state * e;
      estimated_y_ = std::move(y);
      disturbance_ += options_.observer.disturbance * e;
      advanced = true;
    } else {
      *note = absl::StrCat("observer: one-step prediction failed (", st.message(),
                           "); estimate restarted from the measurements");
    }
  } else if (observed_.has_value()) {
    *note = "observer: history does not continue the previous call's; estimate restarted";
  }
  if (!advanced) {
    estimated_y_ = measured.y;
    disturbance_ = Eigen::VectorXd::Zero(ny);
  }
  observed_ = measured;
  request->history.y = estimated_y_;
  return disturbance_.replicate(1, options_.horizon);
}

Eigen::MatrixXd Nmpc::ComputeBias(const NmpcRequest& request, const Eigen::VectorXd& u_prev,
                                  std::string* note) {
  const int ny = predictor_->ny();
  const int nu = predictor_->nu();
  const int n0 = options_.horizon;
  Eigen::MatrixXd zero = Eigen::MatrixXd::Zero(ny, n0);
  if (options_.disturbance == DisturbanceModel::kNone ||
      options_.disturbance == DisturbanceModel::kObserver || past_.empty()) {
    return zero;
  }
  const History& now = request.history;
  // The new window must be the previous one advanced by exactly one sample.
  if (!Continues(past_.front(), now)) {
    *note = "bias: history does not continue the previous call's; bias reset to 0";
    past_.clear();
    applied_.clear();
    return zero;
  }
  applied_.push_front(u_prev);  // u_{k−1} followed H_{k−1}: now applied_[i] follows past_[i]
  const int depth = options_.disturbance == DisturbanceModel::kBias
                        ? 1
                        : std::min(n0, static_cast<int>(past_.size()));
  const Eigen::VectorXd y_k = now.y.col(now.y.cols() - 1);
  Eigen::MatrixXd bias(ny, n0);
  int have = 0;
  for (int i = 1; i <= depth; ++i) {
    // ŷ_{k|k−i}: from H_{k−i} with the inputs applied since, u_{k−i} … u_{k−1}.
    Eigen::MatrixXd plan(nu, i);
    for (int j = 0; j < i; ++j) plan.col(j) = applied_[static_cast<size_t>(i - 1 - j)];
    Eigen::MatrixXd pred;
    const absl::Status st =
        predictor_->Predict(past_[static_cast<size_t>(i - 1)], plan, &pred, nullptr, nullptr);
    if (!st.ok() || pred.rows() != ny || pred.cols() != i || !pred.allFinite()) {
      *note = absl::StrCat("bias: ", i, "-step prediction failed (", st.message(), ")");
      break;
    }
    bias.col(i - 1) = y_k - pred.col(i - 1);
    have = i;
  }
  if (have == 0) {
    absl::StrAppend(note, "; previous bias kept");
    return last_bias_.rows() == ny && last_bias_.cols() == n0 ? last_bias_ : zero;
  }
  for (int i = have; i < n0; ++i) bias.col(i) = bias.col(have - 1);
  return bias;
}

internal::MoveSolution Nmpc::Solve(internal::IpoptSession* session, const MoveProblem& problem,
                                   const Eigen::VectorXd& x0,
                                   const internal::SolverSettings& settings) {
  if (options_.solver == MoveSolver::kIpopt) return session->Solve(problem, x0, settings);
  // A rule predictor's kinks and local minima can stop the SQP far from the best plan: the ramp
  // plans, one prediction each, are compared with the point reached and the best one is a
  // second start.
  return internal::SolveBySqp(
      problem, x0, RampPlans(problem, OrDefault(options_.du_max, problem.nu(), kInf)), settings);
}

bool Nmpc::AcceptSolution(const MoveProblem& problem, const Eigen::VectorXd& x, Rung rung,
                          NmpcResult* result) {
  MoveProblem::Evaluation ev;
  if (!problem.Evaluate(x, false, &ev).ok() || !std::isfinite(ev.merit)) return false;
  result->rung = rung;
  result->plan = problem.Plan(x);
  result->move = result->plan.col(0);
  result->prediction = std::move(ev.prediction);
  result->quality = std::move(ev.quality);
  result->objective = ev.merit;
  last_plan_ = result->plan;
  plan_age_ = 0;
  return true;
}

void Nmpc::ScreenRamps(const MoveProblem& problem, NmpcResult* result) const {
  double best = std::isfinite(result->objective) ? result->objective : kInf;
  std::optional<Eigen::VectorXd> winner;
  MoveProblem::Evaluation winner_ev;
  for (Eigen::VectorXd& x : RampPlans(problem, OrDefault(options_.du_max, problem.nu(), kInf))) {
    MoveProblem::Evaluation ev;
    if (!problem.Evaluate(x, false, &ev).ok() || !std::isfinite(ev.merit)) continue;
    if (ev.merit < best) {
      best = ev.merit;
      winner = std::move(x);
      winner_ev = std::move(ev);
    }
  }
  if (!winner.has_value()) return;
  // The solver's plan stays the warm start of the next call (last_plan_ is not touched): a
  // ramp is a one-sample answer, not a better starting point for the optimizer.
  result->screened = true;
  result->plan = problem.Plan(*winner);
  result->move = result->plan.col(0);
  result->prediction = std::move(winner_ev.prediction);
  result->quality = std::move(winner_ev.quality);
  result->objective = best;
}

void Nmpc::FallBack(const NmpcRequest& request, const Eigen::VectorXd& u_prev,
                    const Eigen::MatrixXd& bias, NmpcResult* result) {
  const int n0 = options_.horizon;
  if (last_plan_.has_value() && plan_age_ < n0 - 1) {
    result->rung = Rung::kShiftedPlan;
    result->plan = ClipPlan(Shift(*last_plan_), u_prev, options_);
    last_plan_ = result->plan;
    ++plan_age_;
  } else {
    result->rung = Rung::kHoldLastInput;
    result->plan = ClipPlan(u_prev.replicate(1, n0), u_prev, options_);
    last_plan_.reset();
    plan_age_ = 0;
  }
  result->move = result->plan.col(0);
  // Report what the predictor thinks of the fallback plan, if it can still answer.
  MoveProblem::Variant all_moves;
  all_moves.control_horizon = n0;
  absl::StatusOr<MoveProblem> problem =
      MoveProblem::Create(*predictor_, options_, request, bias, all_moves);
  MoveProblem::Evaluation ev;
  if (problem.ok() && problem->Evaluate(problem->MovesFromPlan(result->plan), false, &ev).ok()) {
    result->prediction = std::move(ev.prediction);
    result->quality = std::move(ev.quality);
    result->objective = ev.merit;
  } else {
    result->objective = kInf;
  }
}

absl::StatusOr<bool> Nmpc::SolveRelaxed(const NmpcRequest& request,
                                        const std::optional<Eigen::MatrixXd>& warm,
                                        Clock::time_point deadline,
                                        internal::SolverSettings settings, NmpcResult* result) {
  MoveProblem::Variant variant;
  variant.control_horizon = std::min(options_.control_horizon, options_.relaxed.control_horizon);
  variant.move_weight = OrDefault(options_.move_weight, predictor_->nu(), 0.0)
                            .cwiseMax(options_.relaxed.move_weight_floor) *
                        options_.relaxed.move_weight_factor;
  FMPC_ASSIGN_OR_RETURN(MoveProblem relaxed,
                        MoveProblem::Create(*predictor_, options_, request, result->bias, variant));
  settings.max_iterations = options_.relaxed.max_iterations;
  settings.tolerance = options_.relaxed.tolerance;
  settings.acceptable_tolerance = std::max(options_.relaxed.tolerance, 1e-4);
  settings.deadline = deadline;
  const Eigen::VectorXd x0 = warm ? relaxed.MovesFromPlan(*warm)
                                  : Eigen::VectorXd(Eigen::VectorXd::Zero(relaxed.num_variables()));
  const internal::MoveSolution out = Solve(relaxed_session_.get(), relaxed, x0, settings);
  result->relaxed_solve = out.summary;
  const bool done = IsUsable(out.summary.termination) &&
                    AcceptSolution(relaxed, out.x, Rung::kRelaxedSolve, result);
  if (done) result->relaxed_solve.objective = result->objective;
  if (!done) {
    absl::StrAppend(&result->fallback_reason, "; ",
                    Describe("relaxed_solve", result->relaxed_solve));
  }
  return done;
}

absl::StatusOr<NmpcResult> Nmpc::OptimizeMove(const NmpcRequest& measured) {
  const Clock::time_point start = Clock::now();
  const int ny = predictor_->ny();
  NmpcResult result;

  // Validates the request (sizes, finiteness) and fixes u_{k−1} before any state changes.
  FMPC_ASSIGN_OR_RETURN(MoveProblem probe,
                        MoveProblem::Create(*predictor_, options_, measured, Eigen::MatrixXd()));
  const Eigen::VectorXd& u_prev = probe.last_input();
  std::string bias_note;
  // With the observer the problem is posed on the estimated window; otherwise on the measured.
  NmpcRequest request = measured;
  result.bias = options_.disturbance == DisturbanceModel::kObserver
                    ? Observe(u_prev, &request, &bias_note)
                    : ComputeBias(request, u_prev, &bias_note);

  const auto budget = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(options_.time_budget_s));
  const Clock::time_point deadline = std::min(request.deadline, start + budget);
  const Clock::time_point full_deadline =
      deadline <= start ? deadline
                        : start + std::chrono::duration_cast<Clock::duration>(
                                      (deadline - start) * options_.full_solve_time_fraction);

  // Rung 1.
  FMPC_ASSIGN_OR_RETURN(MoveProblem full,
                        MoveProblem::Create(*predictor_, options_, request, result.bias));
  const std::optional<Eigen::MatrixXd> warm =
      last_plan_.has_value() ? std::optional<Eigen::MatrixXd>(Shift(*last_plan_)) : std::nullopt;
  internal::SolverSettings settings;
  settings.max_iterations = options_.max_iterations;
  settings.stall_iterations = options_.stall_iterations;
  settings.tolerance = options_.tolerance;
  settings.acceptable_tolerance = options_.acceptable_tolerance;
  settings.hessian = options_.hessian;
  settings.warm_start = warm.has_value();
  settings.deadline = full_deadline;
  const Eigen::VectorXd x0_full =
      warm ? full.MovesFromPlan(*warm)
           : Eigen::VectorXd(Eigen::VectorXd::Zero(full.num_variables()));
  internal::MoveSolution out = Solve(full_session_.get(), full, x0_full, settings);
  result.full_solve = out.summary;
  bool done =
      IsUsable(out.summary.termination) && AcceptSolution(full, out.x, Rung::kFullSolve, &result);
  if (done) result.full_solve.objective = result.objective;
  if (!done) result.fallback_reason = Describe("full_solve", result.full_solve);

  // Rung 2.
  if (!done && options_.relaxed.enabled) {
    FMPC_ASSIGN_OR_RETURN(done, SolveRelaxed(request, warm, deadline, settings, &result));
  }

  // Rungs 3 and 4.
  if (!done) FallBack(request, u_prev, result.bias, &result);
  // The SQP solver screens the same ramps itself, as starting points (Solve): a ramp that beat
  // its point would have been solved from, so screening again could not win.
  if (options_.screen_ramps && options_.solver == MoveSolver::kIpopt) ScreenRamps(full, &result);
  if (!bias_note.empty()) {
    absl::StrAppend(&result.fallback_reason, result.fallback_reason.empty() ? "" : "; ", bias_note);
  }

  result.slack = NeededSlack(options_.soft_limits, ny, result.prediction);

  if (options_.disturbance == DisturbanceModel::kBias ||
      options_.disturbance == DisturbanceModel::kStepBias) {
    past_.push_front(request.history);
    while (static_cast<int>(past_.size()) > options_.horizon) past_.pop_back();
    while (static_cast<int>(applied_.size()) > options_.horizon) applied_.pop_back();
  }
  last_bias_ = result.bias;
  result.wall_time_s = std::chrono::duration<double>(Clock::now() - start).count();
  return result;
}

}  // namespace fmpc
