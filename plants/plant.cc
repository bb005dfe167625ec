#include "plants/plant.h"

#include <cvodes/cvodes.h>
#include <cvodes/cvodes_ls.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "plants/internal/cvode_callbacks.h"
#include "plants/steady_state.h"
#include "plants/sundials_handles.h"

namespace fmpc {

namespace {

absl::Status CheckVector(const Eigen::VectorXd& v, int expected, std::string_view name) {
  if (v.size() != expected) {
    return absl::InvalidArgumentError(
        absl::StrCat(std::string(name), ": expected ", expected, " entries, got ", v.size()));
  }
  for (int i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat(std::string(name), "[", i, "]: must be finite, got ", v[i]));
    }
  }
  return absl::OkStatus();
}

}  // namespace

Eigen::VectorXd InputConstraints::Apply(const Eigen::VectorXd& u,
                                        const Eigen::VectorXd& u_prev) const {
  Eigen::VectorXd out = u;
  for (int i = 0; i < u.size(); ++i) {
    out[i] = std::clamp(out[i], u_prev[i] - du_max[i], u_prev[i] + du_max[i]);
    out[i] = std::clamp(out[i], u_min[i], u_max[i]);
  }
  return out;
}

absl::Status PlantModel::ValidateInputs(const Eigen::VectorXd& u, const Eigen::VectorXd& d) const {
  FMPC_RETURN_IF_ERROR(CheckVector(u, nu(), "u"));
  return CheckVector(d, nd(), "d");
}

absl::StatusOr<Eigen::VectorXd> PlantModel::Derivatives(const Eigen::VectorXd& x,
                                                        const Eigen::VectorXd& u,
                                                        const Eigen::VectorXd& d) const {
  FMPC_RETURN_IF_ERROR(CheckVector(x, nx(), "x"));
  FMPC_RETURN_IF_ERROR(ValidateInputs(u, d));
  Eigen::VectorXd xdot(nx());
  FMPC_RETURN_IF_ERROR(Rhs(x.data(), u.data(), d.data(), xdot.data()));
  return xdot;
}

absl::StatusOr<Eigen::VectorXd> PlantModel::OutputsOf(const Eigen::VectorXd& x,
                                                      const Eigen::VectorXd& u,
                                                      const Eigen::VectorXd& d) const {
  FMPC_RETURN_IF_ERROR(CheckVector(x, nx(), "x"));
  FMPC_RETURN_IF_ERROR(ValidateInputs(u, d));
  Eigen::VectorXd y(ny());
  Outputs(x.data(), u.data(), d.data(), y.data());
  return y;
}

absl::StatusOr<Eigen::MatrixXd> StateJacobian(const PlantModel& model, const Eigen::VectorXd& x,
                                              const Eigen::VectorXd& u, const Eigen::VectorXd& d) {
  FMPC_ASSIGN_OR_RETURN(Eigen::VectorXd f0, model.Derivatives(x, u, d));
  const int n = model.nx();
  Eigen::MatrixXd jac(n, n);
  Eigen::VectorXd xp = x, fp(n), fm(n);
  for (int j = 0; j < n; ++j) {
    const double h = 1e-7 * std::max(std::abs(x[j]), 1e-3 * model.states()[j].span());
    xp[j] = x[j] + h;
    FMPC_RETURN_IF_ERROR(model.Rhs(xp.data(), u.data(), d.data(), fp.data()));
    xp[j] = x[j] - h;
    FMPC_RETURN_IF_ERROR(model.Rhs(xp.data(), u.data(), d.data(), fm.data()));
    xp[j] = x[j];
    jac.col(j) = (fp - fm) / (2.0 * h);
  }
  return jac;
}

absl::Status PlantOptions::Validate() const {
  if (!(rtol > 0.0 && rtol < 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("rtol: must be in (0, 1), got ", rtol));
  }
  if (!(atol_fraction > 0.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("atol_fraction: must be > 0, got ", atol_fraction));
  }
  if (max_steps_per_sample < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_steps_per_sample: must be >= 1, got ", max_steps_per_sample));
  }
  if (!(noise_percent >= 0.0) || !std::isfinite(noise_percent)) {
    return absl::InvalidArgumentError(
        absl::StrCat("noise_percent: must be finite and >= 0, got ", noise_percent));
  }
  return absl::OkStatus();
}

// Declared in this order so that the context outlives everything created with it.
struct Plant::Integrator {
  SunContext ctx;
  NVector y;
  NVector atol;
  SunMatrix a;
  SunLinearSolver ls;
  CvodeMemory mem;
  internal::CvodeCallbackData data;
  // CVODES counters at the last read; they restart from zero at every CVodeReInit.
  long seen_steps = 0, seen_rhs = 0, seen_jac = 0;
};

Plant::Plant(std::unique_ptr<PlantModel> model, const PlantOptions& options)
    : model_(std::move(model)), options_(options), rng_(options.seed) {
  u_ = model_->nominal_input();
  d_ = model_->nominal_disturbance();
  x_ = model_->InitialGuess(u_, d_);
}

Plant::~Plant() = default;

absl::StatusOr<std::unique_ptr<Plant>> Plant::Create(std::unique_ptr<PlantModel> model,
                                                     const PlantOptions& options) {
  if (model == nullptr) return absl::InvalidArgumentError("model: must not be null");
  FMPC_RETURN_IF_ERROR(options.Validate());
  std::unique_ptr<Plant> plant(new Plant(std::move(model), options));
  FMPC_RETURN_IF_ERROR(plant->BuildIntegrator());
  return plant;
}

absl::Status Plant::BuildIntegrator() {
  auto in = std::make_unique<Integrator>();
  const int n = model_->nx();
  FMPC_ASSIGN_OR_RETURN(in->ctx, SunContext::Create());
  FMPC_ASSIGN_OR_RETURN(in->y, NVector::Serial(n, in->ctx.get()));
  FMPC_ASSIGN_OR_RETURN(in->atol, NVector::Serial(n, in->ctx.get()));
  for (int i = 0; i < n; ++i) {
    in->y.data()[i] = x_[i];
    in->atol.data()[i] = options_.atol_fraction * model_->states()[i].span();
  }
  const JacobianStructure js = model_->jacobian_structure();
  const bool banded = js.kind == JacobianStructure::Kind::kBanded && !options_.force_dense_jacobian;
  if (banded) {
    FMPC_ASSIGN_OR_RETURN(in->a, SunMatrix::Band(n, js.upper, js.lower, in->ctx.get()));
    FMPC_ASSIGN_OR_RETURN(in->ls, SunLinearSolver::Band(in->y.get(), in->a.get(), in->ctx.get()));
  } else {
    FMPC_ASSIGN_OR_RETURN(in->a, SunMatrix::Dense(n, in->ctx.get()));
    FMPC_ASSIGN_OR_RETURN(in->ls, SunLinearSolver::Dense(in->y.get(), in->a.get(), in->ctx.get()));
  }
  FMPC_ASSIGN_OR_RETURN(in->mem, CvodeMemory::Bdf(in->ctx.get()));
  void* mem = in->mem.get();
  in->data.model = model_.get();
  in->data.u = u_.data();
  in->data.d = d_.data();
  int flag = CVodeSetErrHandlerFn(mem, internal::CvodeErrorTrampoline, &in->data);
  if (flag == CV_SUCCESS) flag = CVodeInit(mem, internal::CvodeRhsTrampoline, t_, in->y.get());
  if (flag == CV_SUCCESS) flag = CVodeSetUserData(mem, &in->data);
  if (flag == CV_SUCCESS) flag = CVodeSVtolerances(mem, options_.rtol, in->atol.get());
  if (flag == CV_SUCCESS) flag = CVodeSetLinearSolver(mem, in->ls.get(), in->a.get());
  if (flag == CV_SUCCESS) flag = CVodeSetMaxNumSteps(mem, options_.max_steps_per_sample);
  if (flag != CV_SUCCESS) {
    return absl::InternalError(absl::StrCat("CVODES setup failed: ", CVodeGetReturnFlagName(flag),
                                            " ", in->data.solver_message));
  }
  integrator_ = std::move(in);
  needs_reinit_ = true;
  return absl::OkStatus();
}

absl::Status Plant::SetState(const Eigen::VectorXd& x, double t) {
  FMPC_RETURN_IF_ERROR(CheckVector(x, model_->nx(), "x"));
  if (!std::isfinite(t)) return absl::InvalidArgumentError("t: must be finite");
  x_ = x;
  t_ = t;
  needs_reinit_ = true;
  return absl::OkStatus();
}

absl::Status Plant::InitializeAtSteadyState(const Eigen::VectorXd& u, const Eigen::VectorXd& d,
                                            double t) {
  FMPC_ASSIGN_OR_RETURN(SteadyStateSummary ss, SolveSteadyState(*model_, u, d));
  if (ss.termination != SteadyStateSummary::Termination::kConverged) {
    return absl::FailedPreconditionError(absl::StrCat(
        "steady state of ", std::string(model_->name()), " did not converge: ", ss.message));
  }
  FMPC_RETURN_IF_ERROR(SetState(ss.x, t));
  u_ = model_->input_constraints().Apply(u, u);
  d_ = d;
  return absl::OkStatus();
}

absl::Status Plant::Step(const Eigen::VectorXd& u, const Eigen::VectorXd& d, double ts) {
  FMPC_RETURN_IF_ERROR(model_->ValidateInputs(u, d));
  if (!(ts > 0.0) || !std::isfinite(ts)) {
    return absl::InvalidArgumentError(absl::StrCat("ts: must be finite and > 0, got ", ts));
  }
  const InputConstraints c = model_->input_constraints();
  const Eigen::VectorXd u_sat = u.cwiseMax(c.u_min).cwiseMin(c.u_max);
  Integrator& in = *integrator_;
  void* mem = in.mem.get();
  // A jump in u or d is a discontinuity of f: restart the BDF history there rather than let
  // the error test discover it.
  if (needs_reinit_ || u_sat != u_ || d != d_) {
    u_ = u_sat;
    d_ = d;
    in.data.u = u_.data();
    in.data.d = d_.data();
    Eigen::Map<Eigen::VectorXd>(in.y.data(), model_->nx()) = x_;
    const int flag = CVodeReInit(mem, t_, in.y.get());
    if (flag != CV_SUCCESS) {
      return absl::InternalError(
          absl::StrCat("CVodeReInit: ", CVodeGetReturnFlagName(flag), " ", in.data.solver_message));
    }
    needs_reinit_ = false;
    in.seen_steps = in.seen_rhs = in.seen_jac = 0;
  }
  const double t_end = t_ + ts;
  double t_ret = t_;
  in.data.model_error = absl::OkStatus();
  int flag = CVodeSetStopTime(mem, t_end);
  if (flag == CV_SUCCESS) flag = CVode(mem, t_end, in.y.get(), &t_ret, CV_NORMAL);
  if (flag < 0) {
    needs_reinit_ = true;
    return absl::InternalError(
        absl::StrCat(std::string(model_->name()), ": CVODE failed at t = ", t_ret, ": ",
                     CVodeGetReturnFlagName(flag), " ", in.data.solver_message,
                     in.data.model_error.ok() ? "" : " model: ",
                     in.data.model_error.ok() ? "" : in.data.model_error.message()));
  }
  x_ = Eigen::Map<const Eigen::VectorXd>(in.y.data(), model_->nx());
  t_ = t_end;
  long nst = 0, nfe = 0, nje = 0;
  CVodeGetNumSteps(mem, &nst);
  CVodeGetNumRhsEvals(mem, &nfe);
  CVodeGetNumJacEvals(mem, &nje);
  counters_.steps += nst - in.seen_steps;
  counters_.rhs_evaluations += nfe - in.seen_rhs;
  counters_.jacobian_evaluations += nje - in.seen_jac;
  in.seen_steps = nst;
  in.seen_rhs = nfe;
  in.seen_jac = nje;
  ++counters_.samples;
  return absl::OkStatus();
}

Eigen::VectorXd Plant::TrueOutputs() const {
  Eigen::VectorXd y(model_->ny());
  model_->Outputs(x_.data(), u_.data(), d_.data(), y.data());
  return y;
}

Eigen::VectorXd Plant::Measure() {
  Eigen::VectorXd y = TrueOutputs();
  if (options_.noise_percent > 0.0) {
    std::normal_distribution<double> normal(0.0, 1.0);
    for (int i = 0; i < y.size(); ++i) {
      y[i] += options_.noise_percent / 100.0 * model_->outputs()[i].span() * normal(rng_);
    }
  }
  return y;
}

absl::Status Plant::SetNoise(double percent, uint64_t seed) {
  if (!(percent >= 0.0) || !std::isfinite(percent)) {
    return absl::InvalidArgumentError(
        absl::StrCat("noise_percent: must be finite and >= 0, got ", percent));
  }
  options_.noise_percent = percent;
  options_.seed = seed;
  rng_.seed(seed);
  return absl::OkStatus();
}

}  // namespace fmpc
