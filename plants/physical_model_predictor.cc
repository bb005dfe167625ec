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
#include "plants/internal/cvode_callbacks.h"
#include "plants/steady_state.h"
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

bool SameHistory(const History& a, const History& b) {
  return a.y.rows() == b.y.rows() && a.y.cols() == b.y.cols() && a.u.rows() == b.u.rows() &&
         a.u.cols() == b.u.cols() && a.y == b.y && a.u == b.u;
}

// One CVODES integrator, reused over the segments of one call. With sensitivities, a segment
// integrates k "carried" sensitivity vectors (started at the columns the caller gives, through
// dummy parameters the right-hand side never reads, so their equation is ṡ = ∂f/∂x · s) and nu
// input sensitivities (started at zero, ṡ = ∂f/∂x · s + ∂f/∂u). k may change from segment to
// segment (CVODES' sensitivity memory is then re-allocated).
class SegmentIntegrator {
 public:
  static absl::StatusOr<SegmentIntegrator> Create(const PlantModel& model,
                                                  const PhysicalModelPredictorOptions& o,
                                                  bool sensitivities);

  // Integrates over one sample from x with input u held. With sensitivities (`carried` not
  // null, nx × k with k ≤ max_carried()), fills sens_end (nx × (k + nu)): the carried columns
  // propagated to the end of the sample, then the nu input vectors, which start at
  // `input_start` (nx × nu; null: zero) and are forced by ∂f/∂u.
  absl::Status Step(const Eigen::VectorXd& x, const Eigen::VectorXd& u, const Eigen::VectorXd& d,
                    double ts, const Eigen::MatrixXd* carried, const Eigen::MatrixXd* input_start,
                    Eigen::VectorXd* x_end, Eigen::MatrixXd* sens_end);

  int max_carried() const { return static_cast<int>(p_.size()) - nu_; }
  long steps() const { return steps_; }  // CVODES steps over every Step so far

 private:
  SegmentIntegrator() = default;
  absl::Status Flag(int flag, const char* what) const;
  // (Re)initializes CVODES' sensitivity module for `count` vectors, the first count − nu on
  // dummy parameters, the last nu on the input.
  int InitSensitivities(void* mem, int count);

  const PlantModel* model_ = nullptr;
  PhysicalModelPredictorOptions options_;
  bool sens_ = false;
  int nx_ = 0, nu_ = 0;
  int ns_ = 0;  // sensitivity vectors CVODES is set up for (0: none yet)
  SunContext ctx_;
  NVector y_, atol_;
  SunMatrix a_;
  SunLinearSolver ls_;
  CvodeMemory mem_;
  std::unique_ptr<VectorArray> ys_;
  // The parameter array CVODES perturbs for the difference-quotient sensitivities: the held
  // input first (nu), then dummies the right-hand side never reads (one per carried vector).
  std::vector<double> p_, pbar_;
  std::unique_ptr<internal::CvodeCallbackData> data_;
  bool initialized_ = false;
  long steps_ = 0;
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
  // Carried vectors: at most nx (the state-transition route) or nu·(N − 1) (the input route).
  const int carried = sensitivities ? std::max(s.nx_, s.nu_ * (o.max_horizon - 1)) : 0;
  s.p_.assign(static_cast<size_t>(s.nu_) + carried, 1.0);
  s.pbar_.assign(s.p_.size(), 1.0);
  for (int c = 0; c < s.nu_; ++c) {
    s.pbar_[static_cast<size_t>(c)] = model.inputs()[static_cast<size_t>(c)].span();
  }
  // The callback data lives on the heap so that moving the integrator keeps its address.
  s.data_ = std::make_unique<internal::CvodeCallbackData>();
  s.data_->model = &model;
  s.data_->u = s.p_.data();
  return s;
}

absl::Status SegmentIntegrator::Flag(int flag, const char* what) const {
  if (flag >= 0) return absl::OkStatus();
  std::string reason = data_->model_error.ok() ? "" : std::string(data_->model_error.message());
  return absl::InternalError(absl::StrCat(std::string(model_->name()), ": ", what, ": ",
                                          std::string(CVodeGetReturnFlagName(flag)), " ",
                                          data_->solver_message, " ", reason));
}

int SegmentIntegrator::InitSensitivities(void* mem, int count) {
  if (ns_ != 0) CVodeSensFree(mem);
  ns_ = 0;
  ys_ = std::make_unique<VectorArray>(count, y_.get());
  const int k = count - nu_;
  // Vector s < k rides on dummy parameter nu + s; vector k + c on input c.
  std::vector<int> plist(static_cast<size_t>(count));
  for (int s = 0; s < count; ++s) plist[static_cast<size_t>(s)] = s < k ? nu_ + s : s - k;
  int flag = CVodeSensInit1(mem, count, CV_STAGGERED, nullptr, ys_->get());
  // CVODES copies p's address and plist/pbar's values.
  if (flag == CV_SUCCESS) flag = CVodeSetSensParams(mem, p_.data(), pbar_.data(), plist.data());
  if (flag == CV_SUCCESS) flag = CVodeSensEEtolerances(mem);
  if (flag == CV_SUCCESS) {
    flag = CVodeSetSensErrCon(mem, options_.sensitivity_error_control ? SUNTRUE : SUNFALSE);
  }
  if (flag == CV_SUCCESS) {
    flag = CVodeSetSensDQMethod(
        mem, options_.sensitivity_forward_differences ? CV_FORWARD : CV_CENTERED, 0.0);
  }
  if (flag == CV_SUCCESS) ns_ = count;
  return flag;
}

absl::Status SegmentIntegrator::Step(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                                     const Eigen::VectorXd& d, double ts,
                                     const Eigen::MatrixXd* carried,
                                     const Eigen::MatrixXd* input_start, Eigen::VectorXd* x_end,
                                     Eigen::MatrixXd* sens_end) {
  const bool sens = sens_ && carried != nullptr;
  const int k = sens ? static_cast<int>(carried->cols()) : 0;
  if (sens && (carried->rows() != nx_ || k > max_carried())) {
    return absl::InternalError(absl::StrCat("carried sensitivities: ", carried->rows(), " × ", k,
                                            ", at most ", nx_, " × ", max_carried()));
  }
  for (int i = 0; i < nx_; ++i) y_.data()[i] = x[i];
  for (int c = 0; c < nu_; ++c) p_[static_cast<size_t>(c)] = u[c];
  data_->d = d.data();
  void* mem = mem_.get();
  // Every segment starts afresh at t = 0: the input is discontinuous at sample boundaries.
  int flag = CV_SUCCESS;
  if (!initialized_) {
    flag = CVodeSetErrHandlerFn(mem, internal::CvodeErrorTrampoline, data_.get());
    if (flag == CV_SUCCESS) flag = CVodeInit(mem, internal::CvodeRhsTrampoline, 0.0, y_.get());
    if (flag == CV_SUCCESS) flag = CVodeSetUserData(mem, data_.get());
    if (flag == CV_SUCCESS) flag = CVodeSVtolerances(mem, options_.rtol, atol_.get());
    if (flag == CV_SUCCESS) flag = CVodeSetLinearSolver(mem, ls_.get(), a_.get());
    if (flag == CV_SUCCESS) flag = CVodeSetMaxNumSteps(mem, options_.max_steps_per_sample);
    FMPC_RETURN_IF_ERROR(Flag(flag, "CVODES setup"));
    initialized_ = true;
  } else {
    FMPC_RETURN_IF_ERROR(Flag(CVodeReInit(mem, 0.0, y_.get()), "CVodeReInit"));
  }
  if (sens) {
    if (k + nu_ != ns_) {
      FMPC_RETURN_IF_ERROR(Flag(InitSensitivities(mem, k + nu_), "CVODES sensitivity setup"));
    }
    for (int s = 0; s < ns_; ++s) {
      double* v = ys_->data(s);
      for (int i = 0; i < nx_; ++i) {
        v[i] = s < k ? (*carried)(i, s) : input_start != nullptr ? (*input_start)(i, s - k) : 0.0;
      }
    }
    FMPC_RETURN_IF_ERROR(Flag(CVodeSensReInit(mem, CV_STAGGERED, ys_->get()), "CVodeSensReInit"));
  } else if (ns_ != 0) {
    FMPC_RETURN_IF_ERROR(Flag(CVodeSensToggleOff(mem), "CVodeSensToggleOff"));
  }
  double t_ret = 0.0;
  flag = CVodeSetStopTime(mem, ts);
  if (flag == CV_SUCCESS) flag = CVode(mem, ts, y_.get(), &t_ret, CV_NORMAL);
  FMPC_RETURN_IF_ERROR(Flag(flag, "CVode"));
  long n = 0;
  if (CVodeGetNumSteps(mem, &n) == CV_SUCCESS) steps_ += n;
  x_end->resize(nx_);
  for (int i = 0; i < nx_; ++i) (*x_end)[i] = y_.data()[i];
  if (sens) {
    FMPC_RETURN_IF_ERROR(Flag(CVodeGetSens(mem, &t_ret, ys_->get()), "CVodeGetSens"));
    sens_end->resize(nx_, ns_);
    for (int s = 0; s < ns_; ++s) {
      const double* v = ys_->data(s);
      for (int i = 0; i < nx_; ++i) (*sens_end)(i, s) = v[i];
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
  if (held_after < 0 || held_after > max_horizon) {
    return absl::InvalidArgumentError(absl::StrCat(
        "held_after: must be in [0, max_horizon = ", max_horizon, "], got ", held_after));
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
  return SimulateCounted(x, d, plan, outputs, jacobian, final_state, nullptr);
}

namespace {

// One segment's sensitivities (the routes of SimulateCounted): from the integrator's vectors
// `se`, the carried dx and the held tail at the segment's start become those at its end.
// `tail_started`: the segment began inside the held tail, so the tail's sensitivity enters.
void CarrySensitivities(const Eigen::MatrixXd& se, bool input_route, bool in_tail,
                        bool tail_started, Eigen::MatrixXd* dx, Eigen::MatrixXd* tail) {
  const Eigen::Index nx = dx->rows(), nu = tail->cols(), carried = dx->cols();
  Eigen::MatrixXd dx_next, gamma;
  if (input_route) {
    dx_next = se.leftCols(carried);
    gamma = se.rightCols(nu);  // includes the tail's start when it started
  } else {
    dx_next = se.leftCols(nx) * *dx;
    gamma = se.rightCols(nu);
    if (tail_started) gamma += se.leftCols(nx) * *tail;
  }
  if (in_tail) {
    *tail = std::move(gamma);
    *dx = std::move(dx_next);
  } else {
    dx->resize(nx, carried + nu);
    dx->leftCols(carried) = dx_next;
    dx->rightCols(nu) = gamma;
  }
}

}  // namespace

absl::Status PhysicalModelPredictor::SimulateCounted(
    const Eigen::VectorXd& x, const Eigen::VectorXd& d, const Eigen::MatrixXd& plan,
    Eigen::MatrixXd* outputs, Eigen::MatrixXd* jacobian, Eigen::VectorXd* final_state,
    long* cvode_steps) const {
  const int nu = model_->nu(), ny = model_->ny();
  const int steps = static_cast<int>(plan.cols());
  const bool sens = jacobian != nullptr;
  FMPC_ASSIGN_OR_RETURN(SegmentIntegrator integ,
                        SegmentIntegrator::Create(*model_, options_, sens));
  outputs->resize(ny, steps);
  if (sens) jacobian->setZero(Eigen::Index{ny} * steps, Eigen::Index{nu} * steps);
  const int nx = model_->nx();
  // held_after (Nc): a plan held from column Nc−1 on is differentiated along u_0 … u_{Nc−2}
  // and the held tail u_{Nc−1} = … = u_{N−1} jointly (the header).
  const int nc = options_.held_after;
  bool held = sens && nc >= 1 && steps > nc;
  for (int j = nc; held && j < steps; ++j) held = plan.col(j) == plan.col(nc - 1);
  const int free_cols = held ? nc - 1 : steps;  // planned inputs differentiated one by one
  // At the start of segment j: dx = ∂x_j/∂[u_0 … u_{min(j, free_cols)−1}] (nx × nu·that), column
  // nu·l + c for u_l[c]; tail = ∂x_j/∂(held tail) (nx × nu, zero until segment free_cols).
  // Per segment, the cheaper of two exact routes (the linearized flow composes either way):
  //   input route  carry dx (and the tail) through the segment as sensitivity vectors, plus nu
  //                for u_j (the tail's own vectors once j ≥ free_cols);
  //   state route  nx + nu vectors (Φ_j = ∂x_{j+1}/∂x_j from the identity, Γ_j = ∂x_{j+1}/∂u_j),
  //                then dx ← [Φ_j dx | Γ_j] (tail ← Φ_j tail + Γ_j).
  // The input route costs nu·(j+1) vectors in segment j (at most nu·Nc when held), so it wins
  // while that is ≤ nx + nu: always for the column over a horizon of 10, the first samples for
  // the CSTRs.
  Eigen::MatrixXd dx(nx, 0);
  Eigen::MatrixXd tail = Eigen::MatrixXd::Zero(nx, nu);
  const Eigen::MatrixXd identity = Eigen::MatrixXd::Identity(nx, nx);
  Eigen::VectorXd xc = x, xn;
  Eigen::MatrixXd se, cx, du;
  for (int j = 0; j < steps; ++j) {
    const Eigen::VectorXd u = plan.col(j);
    const bool in_tail = j >= free_cols;  // u_j is the held tail's (held plans only)
    const int carried = static_cast<int>(dx.cols());
    const bool input_route =
        options_.sensitivity_route == SensitivityRoute::kInputs ||
        (options_.sensitivity_route == SensitivityRoute::kCheapest && carried <= nx);
    const Eigen::MatrixXd* start = in_tail && j > free_cols ? &tail : nullptr;
    FMPC_RETURN_IF_ERROR(integ.Step(xc, u, d, options_.sample_period,
                                    sens ? (input_route ? &dx : &identity) : nullptr,
                                    input_route ? start : nullptr, &xn, &se));
    Eigen::VectorXd y(ny);
    model_->Outputs(xn.data(), u.data(), d.data(), y.data());
    outputs->col(j) = y;
    if (sens) {
      CarrySensitivities(se, input_route, in_tail, start != nullptr, &dx, &tail);
      OutputDerivatives(*model_, xn, u, d, &cx, &du);
      const int cols = static_cast<int>(dx.cols());
      if (cols > 0) jacobian->block(Eigen::Index{ny} * j, 0, ny, cols) = cx * dx;
      if (in_tail) {
        jacobian->block(Eigen::Index{ny} * j, Eigen::Index{nu} * free_cols, ny, nu) =
            cx * tail + du;
      } else {
        jacobian->block(Eigen::Index{ny} * j, Eigen::Index{nu} * j, ny, nu) += du;
      }
    }
    xc = xn;
  }
  if (final_state != nullptr) *final_state = xc;
  if (cvode_steps != nullptr) *cvode_steps = integ.steps();
  return absl::OkStatus();
}

absl::Status PhysicalModelPredictor::Predict(const History& history, const Eigen::MatrixXd& plan,
                                             Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                                             PredictionQuality* quality) const {
  FMPC_RETURN_IF_ERROR(CheckPredictorArguments(*this, history, plan, options_.max_horizon));
  if (prediction == nullptr) return absl::InvalidArgumentError("prediction: must not be null");
  if (!h_now_.has_value()) {
    return absl::FailedPreconditionError(
        "state: no state estimate yet; call Observe or SetState first");
  }
  const Eigen::VectorXd& x0 =
      (h_prev_.has_value() && !SameHistory(history, *h_now_) && SameHistory(history, *h_prev_))
          ? x_prev_
          : x_now_;
  long steps = 0;
  FMPC_RETURN_IF_ERROR(SimulateCounted(x0, d_, plan, prediction, jacobian, nullptr, &steps));
  if (jacobian != nullptr) {
    jacobian_predictions_.fetch_add(1, std::memory_order_relaxed);
    jacobian_steps_.fetch_add(steps, std::memory_order_relaxed);
  } else {
    predictions_.fetch_add(1, std::memory_order_relaxed);
    steps_.fetch_add(steps, std::memory_order_relaxed);
  }
  if (quality != nullptr) {
    quality->coverage = Eigen::VectorXd::Ones(plan.cols());
    quality->extrapolated_steps = 0;
  }
  return absl::OkStatus();
}

PhysicalModelCounters PhysicalModelPredictor::counters() const {
  PhysicalModelCounters c;
  c.predictions = predictions_.load(std::memory_order_relaxed);
  c.jacobian_predictions = jacobian_predictions_.load(std::memory_order_relaxed);
  c.steps = steps_.load(std::memory_order_relaxed);
  c.jacobian_steps = jacobian_steps_.load(std::memory_order_relaxed);
  return c;
}

void PhysicalModelPredictor::ResetCounters() {
  predictions_ = 0;
  jacobian_predictions_ = 0;
  steps_ = 0;
  jacobian_steps_ = 0;
}

absl::Status PhysicalModelPredictor::SetState(const Eigen::VectorXd& x, const History& history) {
  if (x.size() != model_->nx() || !x.allFinite()) {
    return absl::InvalidArgumentError(
        absl::StrCat("x: must have ", model_->nx(), " finite entries, got ", x.size()));
  }
  FMPC_RETURN_IF_ERROR(CheckHistory(*this, history));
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
  FMPC_RETURN_IF_ERROR(CheckHistory(*this, history));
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

// ---------------------------------------------------------------------------------------------
// ChannelSubsetModel

absl::StatusOr<std::unique_ptr<ChannelSubsetModel>> ChannelSubsetModel::Create(
    std::unique_ptr<PlantModel> base, std::vector<int> inputs, std::vector<int> outputs,
    Eigen::VectorXd held) {
  if (base == nullptr) return absl::InvalidArgumentError("base: must not be null");
  if (base->nu() > kMaxBaseChannels || base->ny() > kMaxBaseChannels) {
    return absl::InvalidArgumentError(
        absl::StrCat("base: at most ", kMaxBaseChannels, " inputs and outputs"));
  }
  auto check = [](const std::vector<int>& idx, int n, const char* name) -> absl::Status {
    if (idx.empty()) return absl::InvalidArgumentError(absl::StrCat(name, ": must not be empty"));
    for (size_t i = 0; i < idx.size(); ++i) {
      if (idx[i] < 0 || idx[i] >= n) {
        return absl::InvalidArgumentError(
            absl::StrCat(name, "[", i, "]: must be in [0, ", n, "), got ", idx[i]));
      }
      for (size_t k = 0; k < i; ++k) {
        if (idx[k] == idx[i]) {
          return absl::InvalidArgumentError(absl::StrCat(name, ": ", idx[i], " repeated"));
        }
      }
    }
    return absl::OkStatus();
  };
  FMPC_RETURN_IF_ERROR(check(inputs, base->nu(), "inputs"));
  FMPC_RETURN_IF_ERROR(check(outputs, base->ny(), "outputs"));
  if (held.size() != base->nu() || !held.allFinite()) {
    return absl::InvalidArgumentError(
        absl::StrCat("held: must have ", base->nu(), " finite entries, got ", held.size()));
  }
  std::unique_ptr<ChannelSubsetModel> m(new ChannelSubsetModel());
  for (int i : inputs) m->input_tags_.push_back(base->inputs()[static_cast<size_t>(i)]);
  for (int j : outputs) m->output_tags_.push_back(base->outputs()[static_cast<size_t>(j)]);
  m->base_ = std::move(base);
  m->inputs_ = std::move(inputs);
  m->outputs_ = std::move(outputs);
  m->held_ = std::move(held);
  return m;
}

void ChannelSubsetModel::FullInput(const double* u, double* full) const {
  for (Eigen::Index c = 0; c < held_.size(); ++c) full[c] = held_[c];
  for (size_t i = 0; i < inputs_.size(); ++i) full[inputs_[i]] = u[i];
}

Eigen::VectorXd ChannelSubsetModel::nominal_input() const {
  const Eigen::VectorXd full = base_->nominal_input();
  Eigen::VectorXd u(static_cast<Eigen::Index>(inputs_.size()));
  for (size_t i = 0; i < inputs_.size(); ++i) u[static_cast<Eigen::Index>(i)] = full[inputs_[i]];
  return u;
}

InputConstraints ChannelSubsetModel::input_constraints() const {
  const InputConstraints full = base_->input_constraints();
  InputConstraints c;
  const auto n = static_cast<Eigen::Index>(inputs_.size());
  c.u_min.resize(n);
  c.u_max.resize(n);
  c.du_max.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const int k = inputs_[static_cast<size_t>(i)];
    c.u_min[i] = full.u_min[k];
    c.u_max[i] = full.u_max[k];
    c.du_max[i] = full.du_max[k];
  }
  return c;
}

absl::Status ChannelSubsetModel::Rhs(const double* x, const double* u, const double* d,
                                     double* xdot) const noexcept {
  double full[kMaxBaseChannels];
  FullInput(u, full);
  return base_->Rhs(x, full, d, xdot);
}

void ChannelSubsetModel::Outputs(const double* x, const double* u, const double* d,
                                 double* y) const noexcept {
  double full_u[kMaxBaseChannels];
  double full_y[kMaxBaseChannels];
  FullInput(u, full_u);
  base_->Outputs(x, full_u, d, full_y);
  for (size_t j = 0; j < outputs_.size(); ++j) y[j] = full_y[outputs_[j]];
}

Eigen::VectorXd ChannelSubsetModel::InitialGuess(const Eigen::VectorXd& u,
                                                 const Eigen::VectorXd& d) const {
  Eigen::VectorXd full(held_.size());
  FullInput(u.data(), full.data());
  return base_->InitialGuess(full, d);
}

std::unique_ptr<PlantModel> ChannelSubsetModel::Clone() const {
  std::unique_ptr<ChannelSubsetModel> m(new ChannelSubsetModel());
  m->base_ = base_->Clone();
  m->inputs_ = inputs_;
  m->outputs_ = outputs_;
  m->held_ = held_;
  m->input_tags_ = input_tags_;
  m->output_tags_ = output_tags_;
  return m;
}

}  // namespace fmpc
