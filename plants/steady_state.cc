#include "plants/steady_state.h"

#include <Eigen/LU>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"

namespace fmpc {

namespace {

// max_i |f_i| / span_i (the convergence test) and, in *merit, Σ (f_i / span_i)² (the line
// search's merit: smooth, unlike the max-norm); +inf when the model rejects x.
double ScaledResidual(const PlantModel& model, const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                      const Eigen::VectorXd& d, Eigen::VectorXd* f, double* merit) {
  f->resize(model.nx());
  *merit = HUGE_VAL;
  if (!model.Rhs(x.data(), u.data(), d.data(), f->data()).ok()) return HUGE_VAL;
  double r = 0.0, m = 0.0;
  for (int i = 0; i < model.nx(); ++i) {
    const double ri = std::abs((*f)[i]) / model.states()[i].span();
    if (!std::isfinite(ri)) return HUGE_VAL;
    r = std::max(r, ri);
    m += ri * ri;
  }
  *merit = m;
  return r;
}

// Newton from *x with a watchdog line search: the full step is taken even if the merit rises
// (high-purity columns need that: the first steps overshoot the steep composition profiles), for
// at most kWatchdog steps in a row; then Newton returns to the best point and backtracks
// (Armijo). Returns true when converged; counts iterations into *iterations.
bool Newton(const PlantModel& model, const Eigen::VectorXd& u, const Eigen::VectorXd& d,
            const SteadyStateOptions& options, Eigen::VectorXd* x, double* residual,
            int* iterations) {
  constexpr int kWatchdog = 4;
  Eigen::VectorXd f, f_trial;
  double merit = HUGE_VAL, merit_trial = HUGE_VAL;
  *residual = ScaledResidual(model, *x, u, d, &f, &merit);
  Eigen::VectorXd best_x = *x, best_f = f;
  double best_merit = merit, best_residual = *residual;
  int uphill = 0;
  for (int it = 0; it < options.max_newton_iterations; ++it) {
    if (*residual <= options.residual_tolerance) return true;
    ++*iterations;
    absl::StatusOr<Eigen::MatrixXd> jac = StateJacobian(model, *x, u, d);
    if (!jac.ok()) break;
    const Eigen::VectorXd step = Eigen::PartialPivLU<Eigen::MatrixXd>(*jac).solve(-f);
    if (!step.allFinite()) break;
    const Eigen::VectorXd full = *x + step;
    const double r_full = ScaledResidual(model, full, u, d, &f_trial, &merit_trial);
    if (merit_trial < best_merit || (uphill < kWatchdog && merit_trial < 1e8 * best_merit)) {
      uphill = merit_trial < best_merit ? 0 : uphill + 1;
      *x = full;
      *residual = r_full;
      merit = merit_trial;
      f = f_trial;
    } else {
      // Back to the best point, then a backtracking search along its Newton direction.
      *x = best_x;
      f = best_f;
      merit = best_merit;
      *residual = best_residual;
      uphill = 0;
      absl::StatusOr<Eigen::MatrixXd> jb = StateJacobian(model, *x, u, d);
      if (!jb.ok()) break;
      const Eigen::VectorXd sb = Eigen::PartialPivLU<Eigen::MatrixXd>(*jb).solve(-f);
      bool improved = false;
      for (double alpha = 0.5; alpha >= 1.0 / 1024.0 && sb.allFinite(); alpha *= 0.5) {
        const Eigen::VectorXd trial = *x + alpha * sb;
        const double r = ScaledResidual(model, trial, u, d, &f_trial, &merit_trial);
        if (merit_trial <= (1.0 - 1e-4 * alpha) * merit) {
          *x = trial;
          *residual = r;
          merit = merit_trial;
          f = f_trial;
          improved = true;
          break;
        }
      }
      if (!improved) break;
    }
    if (merit < best_merit) {
      best_x = *x;
      best_f = f;
      best_merit = merit;
      best_residual = *residual;
    }
  }
  *x = best_x;
  *residual = best_residual;
  return best_residual <= options.residual_tolerance;
}

}  // namespace

absl::Status SteadyStateOptions::Validate() const {
  if (max_newton_iterations < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_newton_iterations: must be >= 1, got ", max_newton_iterations));
  }
  if (!(residual_tolerance > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("residual_tolerance: must be > 0, got ", residual_tolerance));
  }
  if (!(settle_time >= 0.0) || !std::isfinite(settle_time)) {
    return absl::InvalidArgumentError(
        absl::StrCat("settle_time: must be finite and >= 0, got ", settle_time));
  }
  if (max_settle_rounds < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_settle_rounds: must be >= 0, got ", max_settle_rounds));
  }
  return absl::OkStatus();
}

absl::StatusOr<SteadyStateSummary> SolveSteadyState(const PlantModel& model,
                                                    const Eigen::VectorXd& u,
                                                    const Eigen::VectorXd& d,
                                                    const SteadyStateOptions& options) {
  FMPC_RETURN_IF_ERROR(options.Validate());
  FMPC_RETURN_IF_ERROR(model.ValidateInputs(u, d));
  SteadyStateSummary s;
  s.x = options.initial_state.size() > 0 ? options.initial_state : model.InitialGuess(u, d);
  if (s.x.size() != model.nx()) {
    return absl::InvalidArgumentError(
        absl::StrCat("initial_state: expected ", model.nx(), " entries, got ", s.x.size()));
  }
  const double settle =
      options.settle_time > 0.0 ? options.settle_time : 20000.0 * model.default_sample_period();
  for (;;) {
    Eigen::VectorXd x = s.x;
    const bool ok = Newton(model, u, d, options, &x, &s.residual, &s.newton_iterations);
    if (std::isfinite(s.residual)) s.x = x;
    if (ok) {
      s.termination = SteadyStateSummary::Termination::kConverged;
      s.message = absl::StrCat("converged: residual ", s.residual, " after ", s.newton_iterations,
                               " Newton iterations and ", s.settle_rounds, " settling rounds");
      break;
    }
    if (s.settle_rounds >= options.max_settle_rounds) {
      s.termination = SteadyStateSummary::Termination::kIterationLimit;
      s.message =
          absl::StrCat("not converged: residual ", s.residual, " after ", s.newton_iterations,
                       " Newton iterations and ", s.settle_rounds, " settling rounds");
      break;
    }
    ++s.settle_rounds;
    FMPC_ASSIGN_OR_RETURN(std::unique_ptr<Plant> plant, Plant::Create(model.Clone()));
    FMPC_RETURN_IF_ERROR(plant->SetState(s.x));
    if (absl::Status st = plant->Step(u, d, settle); !st.ok()) {
      s.termination = SteadyStateSummary::Termination::kFailed;
      s.message = absl::StrCat("settling failed: ", st.message());
      break;
    }
    s.x = plant->state();
  }
  s.y.resize(model.ny());
  model.Outputs(s.x.data(), u.data(), d.data(), s.y.data());
  return s;
}

}  // namespace fmpc
