#include "plants/physical_model_predictor.h"

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "plants/steady_state.h"
#include "plants/internal/cvode_callbacks.h"
#include "plants/sundials_handles.h"

namespace fmpc {
namespace {

// Owns an array of N_Vectors (CVODES' sensitivity vectors).
class VectorArray {
 public:
  VectorArray() = default;
  VectorArray(int count, N_Vector like) : count_(count), v_(N_VCloneVectorArray(count, like)) {}
  ~VectorArray() {
    if (v_ != nullptr) N_VDestroyVectorArray(v_, count_);
  }
  VectorArray(const VectorArray&) = delete;
  VectorArray& operator=(const VectorArray&) = delete;
  N_Vector* get() const { return v_; }
  double* data(int i) const { return N_VGetArrayPointer(v_[i]); }

 private:
  int count_ = 0;
  N_Vector* v_ = nullptr;
};

absl::Status CheckFinite(const Eigen::MatrixXd& m, const char* name) {
  for (Eigen::Index c = 0; c < m.cols(); ++c) {
    for (Eigen::Index r = 0; r < m.rows(); ++r) {
      if (!std::isfinite(m(r, c))) {
        return absl::InvalidArgumentError(
            absl::StrCat(name, "(", r, ", ", c, "): must be finite, got ", m(r, c)));
      }
    }
  }
  return absl::OkStatus();
}

absl::Status CheckShape(const Eigen::MatrixXd& m, Eigen::Index rows, Eigen::Index cols,
                        const char* name) {
  if (m.rows() != rows || m.cols() != cols) {
    return absl::InvalidArgumentError(
        absl::StrCat(name, ": must be ", rows, " × ", cols, ", got ", m.rows(), " × ", m.cols()));
  }
  return CheckFinite(m, name);
}

bool SameHistory(const History& a, const History& b) {
  return a.y.rows() == b.y.rows() && a.y.cols() == b.y.cols() && a.u.rows() == b.u.rows() &&
         a.u.cols() == b.u.cols() && a.y == b.y && a.u == b.u;
}

// One CVODES integrator with nx + nu sensitivities, reused over the segments of one call.
class SegmentIntegrator {
 public:
  static absl::StatusOr<SegmentIntegrator> Create(const PlantModel& model,
                                                  const PhysicalModelPredictorOptions& o,
                                                  bool sensitivities);

  // Integrates over one sample from x with input u held. With sensitivities, fills
  // phi (nx × nx) and gamma (nx × nu).
  absl::Status Step(const Eigen::VectorXd& x, const Eigen::VectorXd& u, const Eigen::VectorXd& d,
                    double ts, Eigen::VectorXd* x_end, Eigen::MatrixXd* phi,
                    Eigen::MatrixXd* gamma);

 private:
  SegmentIntegrator() = default;
  absl::Status Flag(int flag, const char* what) const;

  const PlantModel* model_ = nullptr;
  PhysicalModelPredictorOptions options_;
  bool sens_ = false;
  int nx_ = 0, nu_ = 0;
  SunContext ctx_;
  NVector y_, atol_;
  SunMatrix a_;
  SunLinearSolver ls_;
  CvodeMemory mem_;
  std::unique_ptr<VectorArray> ys_;
  // The parameter array CVODES perturbs for the difference-quotient sensitivities: the held
  // input first (nu), then nx dummies the right-hand side never reads.
  std::vector<double> p_, pbar_;
  std::unique_ptr<internal::CvodeCallbackData> data_;
  bool initialized_ = false;
};

absl::StatusOr<SegmentIntegrator> SegmentIntegrator::Create(const PlantModel& model,
                                                            const PhysicalModelPredictorOptions& o,
                                                            bool sensitivities) {
  SegmentIntegrator s;
  s.model_ = &model;
  s.options_ = o;
  s.sens_ = sensitivities;
  s.nx_ = model.nx();
  s.nu_ = model.nu();
  FMPC_ASSIGN_OR_RETURN(s.ctx_, SunContext::Create());
  FMPC_ASSIGN_OR_RETURN(s.y_, NVector::Serial(s.nx_, s.ctx_.get()));
  FMPC_ASSIGN_OR_RETURN(s.atol_, NVector::Serial(s.nx_, s.ctx_.get()));
  for (int i = 0; i < s.nx_; ++i) {
    s.atol_.data()[i] = o.atol_fraction * model.states()[static_cast<size_t>(i)].span();
    s.y_.data()[i] = 0.0;
  }
  const JacobianStructure js = model.jacobian_structure();
  if (js.kind == JacobianStructure::Kind::kBanded) {
    FMPC_ASSIGN_OR_RETURN(s.a_, SunMatrix::Band(s.nx_, js.upper, js.lower, s.ctx_.get()));
    FMPC_ASSIGN_OR_RETURN(s.ls_, SunLinearSolver::Band(s.y_.get(), s.a_.get(), s.ctx_.get()));
  } else {
    FMPC_ASSIGN_OR_RETURN(s.a_, SunMatrix::Dense(s.nx_, s.ctx_.get()));
    FMPC_ASSIGN_OR_RETURN(s.ls_, SunLinearSolver::Dense(s.y_.get(), s.a_.get(), s.ctx_.get()));
  }
  FMPC_ASSIGN_OR_RETURN(s.mem_, CvodeMemory::Bdf(s.ctx_.get()));
  s.p_.assign(static_cast<size_t>(s.nu_ + s.nx_), 1.0);
  s.pbar_.assign(s.p_.size(), 1.0);
  for (int c = 0; c < s.nu_; ++c) {
    s.pbar_[static_cast<size_t>(c)] = model.inputs()[static_cast<size_t>(c)].span();
  }
  // The callback data lives on the heap so that moving the integrator keeps its address.
  s.data_ = std::make_unique<internal::CvodeCallbackData>();
  s.data_->model = &model;
  s.data_->u = s.p_.data();
  if (sensitivities) s.ys_ = std::make_unique<VectorArray>(s.nx_ + s.nu_, s.y_.get());
  return s;
}

absl::Status SegmentIntegrator::Flag(int flag, const char* what) const {
  if (flag >= 0) return absl::OkStatus();
  std::string reason = data_->model_error.ok() ? "" : std::string(data_->model_error.message());
  return absl::InternalError(absl::StrCat(std::string(model_->name()), ": ", what, ": ",
                                          std::string(CVodeGetReturnFlagName(flag)), " ", data_->solver_message,
                                          " ", reason));
}

absl::Status SegmentIntegrator::Step(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                                     const Eigen::VectorXd& d, double ts, Eigen::VectorXd* x_end,
                                     Eigen::MatrixXd* phi, Eigen::MatrixXd* gamma) {
  for (int i = 0; i < nx_; ++i) y_.data()[i] = x[i];
  for (int c = 0; c < nu_; ++c) p_[static_cast<size_t>(c)] = u[c];
  data_->d = d.data();
  if (sens_) {
    for (int s = 0; s < nx_ + nu_; ++s) {
      double* v = ys_->data(s);
      for (int i = 0; i < nx_; ++i) v[i] = (s < nx_ && i == s) ? 1.0 : 0.0;
    }
  }
  void* mem = mem_.get();
  // Every segment starts afresh at t = 0: the input is discontinuous at sample boundaries.
  if (!initialized_) {
    int flag = CVodeSetErrHandlerFn(mem, internal::CvodeErrorTrampoline, data_.get());
    if (flag == CV_SUCCESS) flag = CVodeInit(mem, internal::CvodeRhsTrampoline, 0.0, y_.get());
    if (flag == CV_SUCCESS) flag = CVodeSetUserData(mem, data_.get());
    if (flag == CV_SUCCESS) flag = CVodeSVtolerances(mem, options_.rtol, atol_.get());
    if (flag == CV_SUCCESS) flag = CVodeSetLinearSolver(mem, ls_.get(), a_.get());
    if (flag == CV_SUCCESS) flag = CVodeSetMaxNumSteps(mem, options_.max_steps_per_sample);
    if (sens_) {
      // Parameters: the input (read by f) then nx dummies (not read: their sensitivities are
      // the initial-condition sensitivities, started at the identity).
      std::vector<int> plist(static_cast<size_t>(nx_ + nu_));
      for (int s = 0; s < nx_ + nu_; ++s)
        plist[static_cast<size_t>(s)] = s < nx_ ? nu_ + s : s - nx_;
      if (flag == CV_SUCCESS) {
        flag = CVodeSensInit1(mem, nx_ + nu_, CV_STAGGERED, nullptr, ys_->get());
      }
      // CVODES copies p's address and plist/pbar's values.
      if (flag == CV_SUCCESS) flag = CVodeSetSensParams(mem, p_.data(), pbar_.data(), plist.data());
      if (flag == CV_SUCCESS) flag = CVodeSensEEtolerances(mem);
      if (flag == CV_SUCCESS) flag = CVodeSetSensErrCon(mem, options_.sensitivity_error_control ? SUNTRUE : SUNFALSE);
      if (flag == CV_SUCCESS) flag = CVodeSetSensDQMethod(mem, CV_CENTERED, 0.0);
    }
    FMPC_RETURN_IF_ERROR(Flag(flag, "CVODES setup"));
    initialized_ = true;
  } else {
    int flag = CVodeReInit(mem, 0.0, y_.get());
    if (flag == CV_SUCCESS && sens_) flag = CVodeSensReInit(mem, CV_STAGGERED, ys_->get());
    FMPC_RETURN_IF_ERROR(Flag(flag, "CVodeReInit"));
  }
  double t_ret = 0.0;
  int flag = CVodeSetStopTime(mem, ts);
  if (flag == CV_SUCCESS) flag = CVode(mem, ts, y_.get(), &t_ret, CV_NORMAL);
  FMPC_RETURN_IF_ERROR(Flag(flag, "CVode"));
  x_end->resize(nx_);
  for (int i = 0; i < nx_; ++i) (*x_end)[i] = y_.data()[i];
  if (sens_) {
    FMPC_RETURN_IF_ERROR(Flag(CVodeGetSens(mem, &t_ret, ys_->get()), "CVodeGetSens"));
    phi->resize(nx_, nx_);
    gamma->resize(nx_, nu_);
    for (int s = 0; s < nx_ + nu_; ++s) {
      const double* v = ys_->data(s);
      for (int i = 0; i < nx_; ++i) {
        if (s < nx_) {
          (*phi)(i, s) = v[i];
        } else {
          (*gamma)(i, s - nx_) = v[i];
        }
      }
    }
  }
  return absl::OkStatus();
}

// ∂g/∂x and ∂g/∂u at (x, u, d) by central differences scaled by the tags' spans (the output
// map is algebraic and, for the plants here, linear in the states: exact to rounding).
void OutputDerivatives(const PlantModel& model, const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                       const Eigen::VectorXd& d, Eigen::MatrixXd* cx, Eigen::MatrixXd* du) {
  const int nx = model.nx(), nu = model.nu(), ny = model.ny();
  cx->resize(ny, nx);
  du->resize(ny, nu);
  Eigen::VectorXd yp(ny), ym(ny);
  Eigen::VectorXd xp = x, up = u;
  for (int i = 0; i < nx; ++i) {
    const double h = 1e-6 * model.states()[static_cast<size_t>(i)].span();
    xp[i] = x[i] + h;
    model.Outputs(xp.data(), u.data(), d.data(), yp.data());
    xp[i] = x[i] - h;
    model.Outputs(xp.data(), u.data(), d.data(), ym.data());
    xp[i] = x[i];
    cx->col(i) = (yp - ym) / (2.0 * h);
  }
  for (int c = 0; c < nu; ++c) {
    const double h = 1e-6 * model.inputs()[static_cast<size_t>(c)].span();
    up[c] = u[c] + h;
    model.Outputs(x.data(), up.data(), d.data(), yp.data());
    up[c] = u[c] - h;
    model.Outputs(x.data(), up.data(), d.data(), ym.data());
    up[c] = u[c];
    du->col(c) = (yp - ym) / (2.0 * h);
  }
}

}  // namespace

absl::Status PhysicalModelPredictorOptions::Validate(const PlantModel& model) const {
  if (!(sample_period > 0.0) || !std::isfinite(sample_period)) {
    return absl::InvalidArgumentError(
        absl::StrCat("sample_period: must be finite and > 0, got ", sample_period));
  }
  if (disturbance.size() != 0) {
    if (disturbance.size() != model.nd()) {
      return absl::InvalidArgumentError(absl::StrCat("disturbance: must have ", model.nd(),
                                                     " entries, got ", disturbance.size()));
    }
    if (!disturbance.allFinite()) {
      return absl::InvalidArgumentError("disturbance: must be finite");
    }
  }
  if (initial_disturbance.size() != 0 &&
      (initial_disturbance.size() != model.nd() || !initial_disturbance.allFinite())) {
    return absl::InvalidArgumentError(absl::StrCat("initial_disturbance: must have ", model.nd(),
                                                   " finite entries, got ",
                                                   initial_disturbance.size()));
  }
  if (!(rtol > 0.0 && rtol <= 1e-2)) {
    return absl::InvalidArgumentError(absl::StrCat("rtol: must be in (0, 1e-2], got ", rtol));
  }
  if (!(atol_fraction > 0.0 && atol_fraction < 1.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("atol_fraction: must be in (0, 1), got ", atol_fraction));
  }
  if (max_steps_per_sample < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_steps_per_sample: must be ≥ 1, got ", max_steps_per_sample));
  }
  if (max_horizon < 1 || max_horizon > 10000) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_horizon: must be in [1, 10000], got ", max_horizon));
  }
  if (identify.has_value()) {
    const OnlineIdentificationOptions& id = *identify;
    if (id.index < 0 || id.index >= model.nd()) {
      return absl::InvalidArgumentError(
          absl::StrCat("identify.index: must be in [0, ", model.nd(), "), got ", id.index));
    }
    if (id.window < 1 || id.window > 500) {
      return absl::InvalidArgumentError(
          absl::StrCat("identify.window: must be in [1, 500], got ", id.window));
    }
    if (!(std::isfinite(id.lo) && std::isfinite(id.hi) && id.lo < id.hi)) {
      return absl::InvalidArgumentError(
          absl::StrCat("identify.lo/hi: must be finite with lo < hi, got ", id.lo, ", ", id.hi));
    }
    if (id.max_iterations < 1 || id.max_iterations > 100) {
      return absl::InvalidArgumentError(
          absl::StrCat("identify.max_iterations: must be in [1, 100], got ", id.max_iterations));
    }
  }
  return absl::OkStatus();
}

PhysicalModelPredictor::PhysicalModelPredictor(std::unique_ptr<PlantModel> model,
                                               PhysicalModelPredictorOptions options)
    : model_(std::move(model)), options_(std::move(options)) {
  d_ = options_.disturbance.size() != 0 ? options_.disturbance : model_->nominal_disturbance();
}

absl::StatusOr<std::unique_ptr<PhysicalModelPredictor>> PhysicalModelPredictor::Create(
    std::unique_ptr<PlantModel> model, PhysicalModelPredictorOptions options) {
  if (model == nullptr) return absl::InvalidArgumentError("model: must not be null");
  FMPC_RETURN_IF_ERROR(options.Validate(*model));
  return std::unique_ptr<PhysicalModelPredictor>(
      new PhysicalModelPredictor(std::move(model), std::move(options)));
}

std::string PhysicalModelPredictor::Describe() const {
  std::string d;
  for (int i = 0; i < model_->nd(); ++i) {
    absl::StrAppend(&d, i > 0 ? ", " : "", model_->disturbances()[static_cast<size_t>(i)].name, "=",
                    absl::StrFormat("%.4g", d_[i]));
  }
  std::string s = absl::StrCat("physical model ", std::string(model_->name()), " (", d,
                               absl::StrFormat(", rtol %.0e", options_.rtol), ")");
  if (options_.identify.has_value()) {
    absl::StrAppend(&s, " + eq. 5 identification of ",
                    model_->disturbances()[static_cast<size_t>(options_.identify->index)].name,
                    " over N1=", options_.identify->window);
  }
  return s;
}

absl::Status PhysicalModelPredictor::Simulate(const Eigen::VectorXd& x, const Eigen::VectorXd& d,
                                              const Eigen::MatrixXd& plan, Eigen::MatrixXd* outputs,
                                              Eigen::MatrixXd* jacobian,
                                              Eigen::VectorXd* final_state) const {
  const int nu = model_->nu(), ny = model_->ny();
  const int steps = static_cast<int>(plan.cols());
  const bool sens = jacobian != nullptr;
  FMPC_ASSIGN_OR_RETURN(SegmentIntegrator integ,
                        SegmentIntegrator::Create(*model_, options_, sens));
  outputs->resize(ny, steps);
  if (sens) jacobian->setZero(ny * steps, nu * steps);
  // dx[l] = ∂x_{current}/∂u_l, nx × nu per planned input so far.
  std::vector<Eigen::MatrixXd> dx;
  if (sens) dx.reserve(static_cast<size_t>(steps));
  Eigen::VectorXd xc = x, xn;
  Eigen::MatrixXd phi, gamma, cx, du;
  for (int j = 0; j < steps; ++j) {
    const Eigen::VectorXd u = plan.col(j);
    FMPC_RETURN_IF_ERROR(integ.Step(xc, u, d, options_.sample_period, &xn, &phi, &gamma));
    Eigen::VectorXd y(ny);
    model_->Outputs(xn.data(), u.data(), d.data(), y.data());
    outputs->col(j) = y;
    if (sens) {
      for (Eigen::MatrixXd& m : dx) m = phi * m;
      dx.push_back(gamma);
      OutputDerivatives(*model_, xn, u, d, &cx, &du);
      for (int l = 0; l <= j; ++l) {
        jacobian->block(ny * j, nu * l, ny, nu) = cx * dx[static_cast<size_t>(l)];
      }
      jacobian->block(ny * j, nu * j, ny, nu) += du;
    }
    xc = xn;
  }
  if (final_state != nullptr) *final_state = xc;
  return absl::OkStatus();
}

absl::Status PhysicalModelPredictor::Predict(const History& history, const Eigen::MatrixXd& plan,
                                             Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                                             PredictionQuality* quality) const {
  FMPC_RETURN_IF_ERROR(CheckShape(history.y, ny(), 1, "history.y"));
  FMPC_RETURN_IF_ERROR(CheckShape(history.u, nu(), 1, "history.u"));
  if (plan.rows() != nu() || plan.cols() < 1 || plan.cols() > options_.max_horizon) {
    return absl::InvalidArgumentError(absl::StrCat("plan: must be ", nu(), " × N with 1 ≤ N ≤ ",
                                                   options_.max_horizon, ", got ", plan.rows(),
                                                   " × ", plan.cols()));
  }
  FMPC_RETURN_IF_ERROR(CheckFinite(plan, "plan"));
  if (prediction == nullptr) return absl::InvalidArgumentError("prediction: must not be null");
  if (!h_now_.has_value()) {
    return absl::FailedPreconditionError(
        "state: no state estimate yet; call Observe or SetState first");
  }
  const Eigen::VectorXd& x0 =
      (h_prev_.has_value() && !SameHistory(history, *h_now_) && SameHistory(history, *h_prev_))
          ? x_prev_
          : x_now_;
  FMPC_RETURN_IF_ERROR(Simulate(x0, d_, plan, prediction, jacobian, nullptr));
  if (quality != nullptr) {
    quality->coverage = Eigen::VectorXd::Ones(plan.cols());
    quality->extrapolated_steps = 0;
  }
  return absl::OkStatus();
}

absl::Status PhysicalModelPredictor::SetState(const Eigen::VectorXd& x, const History& history) {
  if (x.size() != model_->nx() || !x.allFinite()) {
    return absl::InvalidArgumentError(
        absl::StrCat("x: must have ", model_->nx(), " finite entries, got ", x.size()));
  }
  FMPC_RETURN_IF_ERROR(CheckShape(history.y, ny(), 1, "history.y"));
  FMPC_RETURN_IF_ERROR(CheckShape(history.u, nu(), 1, "history.u"));
  x_now_ = x;
  h_now_ = history;
  h_prev_.reset();
  window_.clear();
  return absl::OkStatus();
}

void PhysicalModelPredictor::ResetState() {
  x_now_.resize(0);
  x_prev_.resize(0);
  h_now_.reset();
  h_prev_.reset();
  window_.clear();
  d_ = options_.disturbance.size() != 0 ? options_.disturbance : model_->nominal_disturbance();
}

absl::Status PhysicalModelPredictor::Observe(const History& history) {
  FMPC_RETURN_IF_ERROR(CheckShape(history.y, ny(), 1, "history.y"));
  FMPC_RETURN_IF_ERROR(CheckShape(history.u, nu(), 1, "history.u"));
  const Eigen::VectorXd u = history.u.col(0);
  if (!h_now_.has_value()) {
    const Eigen::VectorXd& d0 =
        options_.initial_disturbance.size() != 0 ? options_.initial_disturbance : d_;
    FMPC_ASSIGN_OR_RETURN(SteadyStateSummary ss, SolveSteadyState(*model_, u, d0));
    if (ss.termination != SteadyStateSummary::Termination::kConverged) {
      return absl::InternalError(absl::StrCat("steady state of the model at u = ", u[0],
                                              " did not converge: ", ss.message));
    }
    x_now_ = ss.x;
    h_now_ = history;
    return absl::OkStatus();
  }
  Eigen::MatrixXd y;
  Eigen::VectorXd x_next;
  FMPC_RETURN_IF_ERROR(Simulate(x_now_, d_, u, &y, nullptr, &x_next));
  if (options_.identify.has_value()) {
    window_.push_back(Sample{x_now_, u, history.y.col(0)});
    while (static_cast<int>(window_.size()) > options_.identify->window) window_.pop_front();
  }
  x_prev_ = std::move(x_now_);
  h_prev_ = std::move(h_now_);
  x_now_ = std::move(x_next);
  h_now_ = history;
  if (options_.identify.has_value() &&
      static_cast<int>(window_.size()) == options_.identify->window) {
    return Identify();
  }
  return absl::OkStatus();
}

absl::Status PhysicalModelPredictor::Identify() {
  const OnlineIdentificationOptions& id = *options_.identify;
  const int n1 = static_cast<int>(window_.size());
  Eigen::MatrixXd plan(nu(), n1);
  Eigen::MatrixXd measured(ny(), n1);
  for (int j = 0; j < n1; ++j) {
    plan.col(j) = window_[static_cast<size_t>(j)].u;
    measured.col(j) = window_[static_cast<size_t>(j)].y;
  }
  const Eigen::VectorXd x0 = window_.front().x_before;
  // Residuals scaled by the output spans so that outputs of different units weigh alike.
  Eigen::VectorXd scale(ny());
  for (int r = 0; r < ny(); ++r) scale[r] = 1.0 / model_->outputs()[static_cast<size_t>(r)].span();
  auto residual = [&](double value, Eigen::VectorXd* res, Eigen::VectorXd* x_end) -> absl::Status {
    Eigen::VectorXd d = d_;
    d[id.index] = value;
    Eigen::MatrixXd y;
    FMPC_RETURN_IF_ERROR(Simulate(x0, d, plan, &y, nullptr, x_end));
    const Eigen::MatrixXd e = scale.asDiagonal() * (measured - y);
    *res = Eigen::Map<const Eigen::VectorXd>(e.data(), e.size());
    return absl::OkStatus();
  };
  double est = d_[id.index];
  const double h = 1e-6 * (id.hi - id.lo);
  Eigen::VectorXd r0, rp, rm, x_end;
  for (int it = 0; it < id.max_iterations; ++it) {
    FMPC_RETURN_IF_ERROR(residual(est, &r0, &x_end));
    FMPC_RETURN_IF_ERROR(residual(est + h, &rp, &x_end));
    FMPC_RETURN_IF_ERROR(residual(est - h, &rm, &x_end));
    const Eigen::VectorXd jac = (rp - rm) / (2.0 * h);  // ∂res/∂d
    const double jj = jac.squaredNorm();
    if (!(jj > 0.0)) break;
    const double step = -jac.dot(r0) / jj;
    const double next = std::clamp(est + step, id.lo, id.hi);
    const bool small = std::abs(next - est) <= 1e-9 * (id.hi - id.lo);
    est = next;
    if (small) break;
  }
  // Re-run the window with the estimate: x̂_k and x̂_{k−1} follow the re-identified model.
  d_[id.index] = est;
  Eigen::MatrixXd y;
  Eigen::VectorXd x_now;
  FMPC_RETURN_IF_ERROR(Simulate(x0, d_, plan, &y, nullptr, &x_now));
  if (n1 >= 2) {
    Eigen::VectorXd x_prev;
    FMPC_RETURN_IF_ERROR(Simulate(x0, d_, plan.leftCols(n1 - 1), &y, nullptr, &x_prev));
    x_prev_ = x_prev;
  } else {
    x_prev_ = x0;
  }
  x_now_ = x_now;
  // Keep the window's starting states consistent with the new estimate.
  Eigen::VectorXd xs = x0;
  for (int j = 0; j < n1; ++j) {
    window_[static_cast<size_t>(j)].x_before = xs;
    Eigen::VectorXd xn;
    FMPC_RETURN_IF_ERROR(Simulate(xs, d_, plan.col(j), &y, nullptr, &xn));
    xs = xn;
  }
  return absl::OkStatus();
}

}  // namespace fmpc
