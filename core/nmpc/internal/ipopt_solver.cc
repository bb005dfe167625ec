#include "core/nmpc/internal/ipopt_solver.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <sstream>
#include <string>
#include <utility>

#include "IpIpoptApplication.hpp"
#include "IpSolveStatistics.hpp"
#include "IpTNLP.hpp"
#include "absl/strings/str_cat.h"

namespace fmpc {

const char* SolveTerminationName(SolveTermination t) {
  switch (t) {
    case SolveTermination::kNotRun:
      return "not_run";
    case SolveTermination::kConverged:
      return "converged";
    case SolveTermination::kIterationLimit:
      return "iteration_limit";
    case SolveTermination::kTimeLimit:
      return "time_limit";
    case SolveTermination::kStalled:
      return "stalled";
    case SolveTermination::kFailed:
      return "failed";
  }
  return "unknown";
}

namespace internal {
namespace {

using Clock = std::chrono::steady_clock;
using Ipopt::Index;
using Ipopt::Number;

// Ipopt's default nlp_{lower,upper}_bound_inf is ±1e19: anything beyond means "no bound".
constexpr double kIpoptInf = 1e20;
// Hard-feasibility tolerance for "best point" bookkeeping; Ipopt relaxes bounds by 1e-8
// (bound_relax_factor), and Project() removes what is left.
constexpr double kFeasibilityTolerance = 1e-6;

double ToIpopt(double bound) {
  if (bound == std::numeric_limits<double>::infinity()) return kIpoptInf;
  if (bound == -std::numeric_limits<double>::infinity()) return -kIpoptInf;
  return bound;
}

const char* SolverReturnName(Ipopt::SolverReturn s) {
  switch (s) {
    case Ipopt::SUCCESS:
      return "SUCCESS";
    case Ipopt::MAXITER_EXCEEDED:
      return "MAXITER_EXCEEDED";
    case Ipopt::CPUTIME_EXCEEDED:
      return "CPUTIME_EXCEEDED";
    case Ipopt::STOP_AT_TINY_STEP:
      return "STOP_AT_TINY_STEP";
    case Ipopt::STOP_AT_ACCEPTABLE_POINT:
      return "STOP_AT_ACCEPTABLE_POINT";
    case Ipopt::LOCAL_INFEASIBILITY:
      return "LOCAL_INFEASIBILITY";
    case Ipopt::USER_REQUESTED_STOP:
      return "USER_REQUESTED_STOP";
    case Ipopt::FEASIBLE_POINT_FOUND:
      return "FEASIBLE_POINT_FOUND";
    case Ipopt::DIVERGING_ITERATES:
      return "DIVERGING_ITERATES";
    case Ipopt::RESTORATION_FAILURE:
      return "RESTORATION_FAILURE";
    case Ipopt::ERROR_IN_STEP_COMPUTATION:
      return "ERROR_IN_STEP_COMPUTATION";
    case Ipopt::INVALID_NUMBER_DETECTED:
      return "INVALID_NUMBER_DETECTED";
    case Ipopt::TOO_FEW_DEGREES_OF_FREEDOM:
      return "TOO_FEW_DEGREES_OF_FREEDOM";
    case Ipopt::INVALID_OPTION:
      return "INVALID_OPTION";
    case Ipopt::OUT_OF_MEMORY:
      return "OUT_OF_MEMORY";
    case Ipopt::INTERNAL_ERROR:
      return "INTERNAL_ERROR";
    case Ipopt::UNASSIGNED:
      return "UNASSIGNED";
  }
  return "UNKNOWN";
}

// The TNLP adapter. Every eval_* is a trampoline into noexcept code: a predictor error or an
// exception becomes `false` for Ipopt, and the first reason is kept for the Summary.
class MoveTnlp : public Ipopt::TNLP {
 public:
  explicit MoveTnlp(bool gauss_newton) : gauss_newton_(gauss_newton) {}

  // Points the adapter at a new problem of the same structure (ReOptimizeTNLP needs the same
  // TNLP object) and clears everything the previous solve left.
  void Reset(const MoveProblem* problem, Eigen::VectorXd x0, const SolverSettings& settings) {
    problem_ = problem;
    x0_ = std::move(x0);
    deadline_ = settings.deadline;
    stall_iterations_ = settings.stall_iterations;
    stall_tolerance_ = settings.tolerance;
    progress_merit_ = std::numeric_limits<double>::infinity();
    progress_inf_du_ = std::numeric_limits<double>::infinity();
    progress_iteration_ = 0;
    stalled_ = false;
    problem_->Bounds(&x_lo_, &x_hi_, &g_lo_, &g_hi_);
    cache_valid_ = false;
    cache_has_derivatives_ = false;
    best_x_.resize(0);
    best_merit_ = std::numeric_limits<double>::infinity();
    first_error_.clear();
    iterations_ = 0;
    function_evaluations_ = 0;
    gradient_evaluations_ = 0;
    deadline_hit_ = false;
    finalized_ = false;
    status_ = Ipopt::UNASSIGNED;
    final_x_.resize(0);
  }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = problem_->num_variables();
    m = problem_->num_constraints();
    const int nu = problem_->nu();
    const int nc = problem_->control_horizon();
    nnz_jac_g = nu * nc * (nc + 1) / 2 +
                static_cast<Index>(problem_->soft_rows().size()) * (problem_->num_moves() + 1);
    const Index nv = problem_->num_variables();
    nnz_h_lag = gauss_newton_ ? nv * (nv + 1) / 2 : 0;
    index_style = C_STYLE;
    return true;
  }

  bool get_bounds_info(Index n, Number* x_l, Number* x_u, Index m, Number* g_l,
                       Number* g_u) override {
    for (Index i = 0; i < n; ++i) {
      x_l[i] = ToIpopt(x_lo_[i]);
      x_u[i] = ToIpopt(x_hi_[i]);
    }
    for (Index i = 0; i < m; ++i) {
      g_l[i] = ToIpopt(g_lo_[i]);
      g_u[i] = ToIpopt(g_hi_[i]);
    }
    return true;
  }

  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* /*z_L*/,
                          Number* /*z_U*/, Index /*m*/, bool init_lambda,
                          Number* /*lambda*/) override {
    if (init_z || init_lambda) return false;  // no dual warm start is offered
    if (init_x) {
      for (Index i = 0; i < n; ++i) x[i] = x0_[i];
    }
    return true;
  }

  bool eval_f(Index n, const Number* x, bool /*new_x*/, Number& obj_value) override {
    const MoveProblem::Evaluation* ev = EvaluateAt(n, x, false);
    if (ev == nullptr) return false;
    obj_value = ev->objective;
    return true;
  }

  bool eval_grad_f(Index n, const Number* x, bool /*new_x*/, Number* grad_f) override {
    const MoveProblem::Evaluation* ev = EvaluateAt(n, x, true);
    if (ev == nullptr) return false;
    for (Index i = 0; i < n; ++i) grad_f[i] = ev->gradient[i];
    return true;
  }

  bool eval_g(Index n, const Number* x, bool /*new_x*/, Index m, Number* g) override {
    const MoveProblem::Evaluation* ev = EvaluateAt(n, x, false);
    if (ev == nullptr) return false;
    for (Index i = 0; i < m; ++i) g[i] = ev->constraints[i];
    return true;
  }

  bool eval_jac_g(Index n, const Number* x, bool /*new_x*/, Index /*m*/, Index /*nele_jac*/,
                  Index* i_row, Index* j_col, Number* values) override {
    const int nu = problem_->nu();
    const int nc = problem_->control_horizon();
    const int nm = problem_->num_moves();
    if (values == nullptr) {
      Index k = 0;
      for (int j = 0; j < nc; ++j) {
        for (int c = 0; c < nu; ++c) {
          for (int l = 0; l <= j; ++l) {
            i_row[k] = nu * j + c;
            j_col[k] = nu * l + c;
            ++k;
          }
        }
      }
      const auto& rows = problem_->soft_rows();
      for (size_t r = 0; r < rows.size(); ++r) {
        const Index g = problem_->num_input_rows() + static_cast<Index>(r);
        for (int v = 0; v < nm; ++v) {
          i_row[k] = g;
          j_col[k] = v;
          ++k;
        }
        i_row[k] = g;
        j_col[k] = nm + rows[r].slack;
        ++k;
      }
      return true;
    }
    Index k = 0;
    for (int j = 0; j < nc; ++j) {
      for (int c = 0; c < nu; ++c) {
        for (int l = 0; l <= j; ++l) values[k++] = 1.0;
      }
    }
    if (problem_->soft_rows().empty()) return true;
    const MoveProblem::Evaluation* ev = EvaluateAt(n, x, true);
    if (ev == nullptr) return false;
    const auto& rows = problem_->soft_rows();
    for (size_t r = 0; r < rows.size(); ++r) {
      const Index g = problem_->num_input_rows() + static_cast<Index>(r);
      for (int v = 0; v < nm; ++v) values[k++] = ev->constraint_jacobian(g, v);
      values[k++] = ev->constraint_jacobian(g, nm + rows[r].slack);
    }
    return true;
  }

  // Gauss–Newton: obj_factor · (2 GᵀQG + 2R ...), the lower triangle, dense; the constraint
  // curvature (λ) is ignored by design.
  bool eval_h(Index n, const Number* x, bool /*new_x*/, Number obj_factor, Index /*m*/,
              const Number* /*lambda*/, bool /*new_lambda*/, Index /*nele_hess*/, Index* i_row,
              Index* j_col, Number* values) override {
    if (!gauss_newton_) return false;
    if (values == nullptr) {
      Index k = 0;
      for (Index r = 0; r < n; ++r) {
        for (Index c = 0; c <= r; ++c) {
          i_row[k] = r;
          j_col[k] = c;
          ++k;
        }
      }
      return true;
    }
    const MoveProblem::Evaluation* ev = EvaluateAt(n, x, true);
    if (ev == nullptr) return false;
    Index k = 0;
    for (Index r = 0; r < n; ++r) {
      for (Index c = 0; c <= r; ++c) values[k++] = obj_factor * ev->gauss_newton_hessian(r, c);
    }
    return true;
  }

  bool intermediate_callback(Ipopt::AlgorithmMode /*mode*/, Index iter, Number /*obj_value*/,
                             Number /*inf_pr*/, Number inf_du, Number /*mu*/, Number /*d_norm*/,
                             Number /*regularization_size*/, Number /*alpha_du*/,
                             Number /*alpha_pr*/, Index /*ls_trials*/,
                             const Ipopt::IpoptData* /*ip_data*/,
                             Ipopt::IpoptCalculatedQuantities* /*ip_cq*/) override {
    iterations_ = iter;
    if (Clock::now() >= deadline_) {
      deadline_hit_ = true;
      return false;  // 3.11 has no max_wall_time: stopping here is the wall-time cap
    }
    // Progress: the best hard-feasible merit seen (line-search trials included) gained more
    // than tol, or the dual infeasibility halved. A kink of the predictor at the minimum does
    // neither (inf_du oscillates, the best point stays); a converging tail, even L-BFGS's slow
    // one with gains far below tol, keeps shrinking inf_du.
    const bool merit_gain =
        best_merit_ < progress_merit_ - stall_tolerance_ * std::max(1.0, std::abs(best_merit_));
    const bool dual_gain = inf_du < 0.5 * progress_inf_du_;
    if (merit_gain || dual_gain) {
      if (merit_gain) progress_merit_ = best_merit_;
      progress_inf_du_ = std::min(progress_inf_du_, inf_du);
      progress_iteration_ = iter;
    } else if (stall_iterations_ > 0 && has_best() &&
               iter - progress_iteration_ >= stall_iterations_) {
      stalled_ = true;
      return false;
    }
    return true;
  }

  void finalize_solution(Ipopt::SolverReturn status, Index n, const Number* x,
                         const Number* /*z_L*/, const Number* /*z_U*/, Index /*m*/,
                         const Number* /*g*/, const Number* /*lambda*/, Number /*obj_value*/,
                         const Ipopt::IpoptData* /*ip_data*/,
                         Ipopt::IpoptCalculatedQuantities* /*ip_cq*/) override {
    status_ = status;
    finalized_ = true;
    final_x_ = Eigen::Map<const Eigen::VectorXd>(x, n);
  }

  bool finalized() const { return finalized_; }
  Ipopt::SolverReturn status() const { return status_; }
  const Eigen::VectorXd& final_x() const { return final_x_; }
  bool deadline_hit() const { return deadline_hit_; }
  bool stalled() const { return stalled_; }
  int stall_iterations() const { return stall_iterations_; }
  int iterations() const { return iterations_; }
  int function_evaluations() const { return function_evaluations_; }
  int gradient_evaluations() const { return gradient_evaluations_; }
  const std::string& first_error() const { return first_error_; }
  bool has_best() const { return best_x_.size() > 0; }
  const Eigen::VectorXd& best_x() const { return best_x_; }
  double best_merit() const { return best_merit_; }

 private:
  // Evaluates at x, reusing the cached evaluation when x is unchanged (Ipopt asks for f, g and
  // their derivatives at the same point). Returns null on failure, keeping the first reason.
  const MoveProblem::Evaluation* EvaluateAt(Index n, const Number* x,
                                            bool with_derivatives) noexcept {
    try {
      const Eigen::Map<const Eigen::VectorXd> xv(x, n);
      const bool same = cache_valid_ && cache_x_.size() == n && cache_x_ == xv;
      if (same && (cache_has_derivatives_ || !with_derivatives)) return &cache_;
      cache_valid_ = false;
      const absl::Status status = problem_->Evaluate(xv, with_derivatives, &cache_);
      if (with_derivatives) {
        ++gradient_evaluations_;
      } else {
        ++function_evaluations_;
      }
      if (!status.ok()) {
        if (first_error_.empty()) first_error_ = std::string(status.message());
        return nullptr;
      }
      cache_x_ = xv;
      cache_valid_ = true;
      cache_has_derivatives_ = with_derivatives;
      if (std::isfinite(cache_.merit) && cache_.merit < best_merit_ &&
          problem_->IsHardFeasible(cache_x_, kFeasibilityTolerance)) {
        best_merit_ = cache_.merit;
        best_x_ = cache_x_;
      }
      return &cache_;
    } catch (const std::exception& e) {
      if (first_error_.empty()) first_error_ = absl::StrCat("exception: ", e.what());
    } catch (...) {
      if (first_error_.empty()) first_error_ = "exception: unknown";
    }
    cache_valid_ = false;
    return nullptr;
  }

  const bool gauss_newton_;
  const MoveProblem* problem_ = nullptr;
  Eigen::VectorXd x0_;
  Clock::time_point deadline_;
  int stall_iterations_ = 0;
  double stall_tolerance_ = 0.0;
  double progress_merit_ = std::numeric_limits<double>::infinity();   // best merit at last gain
  double progress_inf_du_ = std::numeric_limits<double>::infinity();  // least inf_du at a gain
  int progress_iteration_ = 0;
  bool stalled_ = false;
  Eigen::VectorXd x_lo_, x_hi_, g_lo_, g_hi_;

  MoveProblem::Evaluation cache_;
  Eigen::VectorXd cache_x_;
  bool cache_valid_ = false;
  bool cache_has_derivatives_ = false;

  Eigen::VectorXd best_x_;
  double best_merit_ = std::numeric_limits<double>::infinity();
  std::string first_error_;
  int iterations_ = 0;
  int function_evaluations_ = 0;
  int gradient_evaluations_ = 0;
  bool deadline_hit_ = false;
  bool finalized_ = false;
  Ipopt::SolverReturn status_ = Ipopt::UNASSIGNED;
  Eigen::VectorXd final_x_;
};

// Every Ipopt/MUMPS call in the process runs under this lock (created once, never destroyed).
std::mutex& IpoptMutex() {
  static std::mutex* mu = new std::mutex;
  return *mu;
}

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

void Classify(const MoveTnlp& tnlp, const MoveProblem& problem, MoveSolution* out) {
  SolveSummary& s = out->summary;
  const Ipopt::SolverReturn st = tnlp.status();
  s.ipopt_status = static_cast<int>(st);
  s.message = SolverReturnName(st);
  if (!tnlp.first_error().empty()) absl::StrAppend(&s.message, "; ", tnlp.first_error());

  const bool converged = st == Ipopt::SUCCESS || st == Ipopt::STOP_AT_ACCEPTABLE_POINT ||
                         st == Ipopt::STOP_AT_TINY_STEP;
  const bool final_ok = tnlp.finalized() && tnlp.final_x().size() == problem.num_variables() &&
                        tnlp.final_x().allFinite();
  if (converged && final_ok) {
    s.termination = SolveTermination::kConverged;
    out->x = problem.Project(tnlp.final_x());
    return;
  }
  const bool time_limit =
      st == Ipopt::CPUTIME_EXCEEDED || (st == Ipopt::USER_REQUESTED_STOP && tnlp.deadline_hit());
  const bool iteration_limit = st == Ipopt::MAXITER_EXCEEDED;
  const bool stalled = st == Ipopt::USER_REQUESTED_STOP && tnlp.stalled();
  if (stalled && tnlp.has_best()) {
    s.termination = SolveTermination::kStalled;
    s.message = absl::StrCat("STALLED: no gain in merit or dual infeasibility for ",
                             tnlp.stall_iterations(), " iterations");
    out->x = problem.Project(tnlp.best_x());
    s.objective = tnlp.best_merit();
    return;
  }
  if ((time_limit || iteration_limit) && tnlp.has_best()) {
    s.termination = time_limit ? SolveTermination::kTimeLimit : SolveTermination::kIterationLimit;
    out->x = problem.Project(tnlp.best_x());
    s.objective = tnlp.best_merit();
    return;
  }
  if (time_limit || iteration_limit) absl::StrAppend(&s.message, "; no hard-feasible point");
  s.termination = SolveTermination::kFailed;
}

// Creates the Ipopt application on the first solve: no console journal (nothing Ipopt
// writes can reach stdout) and no options file. False when Ipopt's Initialize fails.
bool EnsureApplication(Ipopt::SmartPtr<Ipopt::IpoptApplication>* app) {
  if (Ipopt::IsValid(*app)) return true;
  *app = new Ipopt::IpoptApplication(/*create_console_out=*/false);
  (*app)->Options()->SetIntegerValue("print_level", 0);
  (*app)->Options()->SetStringValue("sb", "yes");
  std::istringstream no_options_file;  // never read ./ipopt.opt
  if ((*app)->Initialize(no_options_file) != Ipopt::Solve_Succeeded) {
    *app = nullptr;
    return false;
  }
  return true;
}

// The options of one solve, set again before every solve of a reused application.
void SetSolveOptions(const MoveProblem& problem, const SolverSettings& settings, bool gauss_newton,
                     const Ipopt::SmartPtr<Ipopt::OptionsList>& opt) {
  opt->SetIntegerValue("print_level", 0);
  opt->SetStringValue("sb", "yes");
  opt->SetStringValue("hessian_approximation", gauss_newton ? "exact" : "limited-memory");
  opt->SetIntegerValue("max_iter", settings.max_iterations);
  opt->SetNumericValue("tol", settings.tolerance);
  opt->SetNumericValue("acceptable_tol", settings.acceptable_tolerance);
  // No max_cpu_time: on a re-optimized application Ipopt 3.11 counts it from the application's
  // first solve, which cuts every later solve off at iteration 0 (docs/NMPC.md §4). The
  // wall-time cap is intermediate_callback alone.
  opt->SetNumericValue("max_cpu_time", 1e6);
  // From a warm start the barrier can start small and the point need not be pushed far from
  // its bounds, which saves iterations (docs/NMPC.md §6). Cold starts keep Ipopt's defaults.
  opt->SetNumericValue("mu_init", settings.warm_start ? 1e-4 : 0.1);
  opt->SetNumericValue("bound_push", settings.warm_start ? 1e-6 : 1e-2);
  opt->SetNumericValue("bound_frac", settings.warm_start ? 1e-6 : 1e-2);
  opt->SetStringValue("jac_d_constant", problem.soft_rows().empty() ? "yes" : "no");
  opt->SetStringValue("mu_strategy", "monotone");
  // MUMPS' default workspace is 10× its estimate (mumps_mem_percent 1000): on problems this
  // small the page faults of that allocation cost more than the factorization (docs/NMPC.md
  // §6).
  opt->SetIntegerValue("mumps_mem_percent", 10);
}

}  // namespace

struct IpoptSession::Impl {
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  Ipopt::SmartPtr<MoveTnlp> tnlp;
  // The structure the last solve had: ReOptimizeTNLP is valid only for the same one.
  std::array<int, 4> structure{-1, -1, -1, -1};
  bool solved_once = false;
};

IpoptSession::IpoptSession() : impl_(std::make_unique<Impl>()) {}

IpoptSession::~IpoptSession() {
  // MUMPS' instance is released inside Ipopt's destructors: under the same lock as its use.
  std::lock_guard<std::mutex> lock(IpoptMutex());
  impl_.reset();
}

MoveSolution IpoptSession::Solve(const MoveProblem& problem, const Eigen::VectorXd& x0,
                                 const SolverSettings& settings) noexcept {
  MoveSolution out;
  out.summary.num_variables = problem.num_variables();
  out.summary.num_constraints = problem.num_constraints();
  out.summary.objective = std::numeric_limits<double>::infinity();
  const Clock::time_point start = Clock::now();
  try {
    Eigen::VectorXd start_x = x0.size() == problem.num_variables()
                                  ? x0
                                  : Eigen::VectorXd(Eigen::VectorXd::Zero(problem.num_variables()));
    start_x = problem.Project(start_x);
    const bool gauss_newton = settings.hessian == HessianApproximation::kGaussNewton;
    const std::array<int, 4> structure{problem.num_variables(), problem.num_constraints(),
                                       problem.control_horizon(), gauss_newton ? 1 : 0};

    std::lock_guard<std::mutex> lock(IpoptMutex());
    Impl& s = *impl_;
    if (!EnsureApplication(&s.app)) {
      out.summary.termination = SolveTermination::kFailed;
      out.summary.message = "ipopt: Initialize failed";
      return out;
    }
    const bool reuse = s.solved_once && structure == s.structure && Ipopt::IsValid(s.tnlp);
    if (!reuse) s.tnlp = new MoveTnlp(gauss_newton);
    s.tnlp->Reset(&problem, start_x, settings);

    SetSolveOptions(problem, settings, gauss_newton, s.app->Options());

    const Ipopt::SmartPtr<Ipopt::TNLP> as_tnlp(Ipopt::GetRawPtr(s.tnlp));
    // Same structure as last time: keep the algorithm objects and MUMPS' symbolic analysis.
    if (reuse) {
      s.app->ReOptimizeTNLP(as_tnlp);
    } else {
      s.app->OptimizeTNLP(as_tnlp);
    }
    s.structure = structure;
    s.solved_once = true;
    const MoveTnlp& tnlp = *s.tnlp;
    out.summary.iterations = tnlp.iterations();
    if (Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = s.app->Statistics();
        Ipopt::IsValid(stats)) {
      out.summary.iterations = stats->IterationCount();
    }
    out.summary.function_evaluations = tnlp.function_evaluations();
    out.summary.gradient_evaluations = tnlp.gradient_evaluations();
    Classify(tnlp, problem, &out);
  } catch (const std::exception& e) {
    out.summary.termination = SolveTermination::kFailed;
    out.summary.message = absl::StrCat("ipopt: exception: ", e.what());
    impl_->solved_once = false;  // never re-optimize from a state an exception interrupted
  } catch (...) {
    out.summary.termination = SolveTermination::kFailed;
    out.summary.message = "ipopt: unknown exception";
    impl_->solved_once = false;
  }
  out.summary.wall_time_s = Seconds(Clock::now() - start);
  return out;
}

MoveSolution SolveMoveProblem(const MoveProblem& problem, const Eigen::VectorXd& x0,
                              const SolverSettings& settings) noexcept {
  IpoptSession session;
  return session.Solve(problem, x0, settings);
}

}  // namespace internal
}  // namespace fmpc
