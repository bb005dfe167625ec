#include "core/nmpc/problem.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"

namespace fmpc {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kDefaultSlackQuadraticWeight = 1e3;

absl::Status Invalid(const std::string& field, const std::string& expected, double got) {
  return absl::InvalidArgumentError(absl::StrCat(field, ": must be ", expected, ", got ", got));
}

// Empty is allowed (the documented default); otherwise exactly `size` elements.
absl::Status CheckSize(const std::string& field, const Eigen::VectorXd& v, int size,
                       const char* what) {
  if (v.size() != 0 && v.size() != size) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": must have ", size, " elements (", what,
                                                   ") or none, got ", v.size()));
  }
  return absl::OkStatus();
}

absl::Status CheckNonNegative(const std::string& field, const Eigen::VectorXd& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i]) || v[i] < 0.0) {
      return Invalid(absl::StrCat(field, "[", i, "]"), "finite and >= 0", v[i]);
    }
  }
  return absl::OkStatus();
}

absl::Status CheckNotNan(const std::string& field, const Eigen::VectorXd& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (std::isnan(v[i])) return Invalid(absl::StrCat(field, "[", i, "]"), "a number", v[i]);
  }
  return absl::OkStatus();
}

absl::Status CheckOrdered(const std::string& lo_name, const Eigen::VectorXd& lo,
                          const std::string& hi_name, const Eigen::VectorXd& hi) {
  if (lo.size() == 0 || hi.size() == 0) return absl::OkStatus();
  for (Eigen::Index i = 0; i < lo.size(); ++i) {
    if (lo[i] > hi[i]) {
      return absl::InvalidArgumentError(absl::StrCat(lo_name, "[", i, "]: must be <= ", hi_name,
                                                     "[", i, "] = ", hi[i], ", got ", lo[i]));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckRange(const std::string& field, double v, double lo, double hi, bool lo_open) {
  const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && v <= hi;
  if (!ok) {
    return Invalid(field, absl::StrCat("in ", lo_open ? "(" : "[", lo, ", ", hi, "]"), v);
  }
  return absl::OkStatus();
}

absl::Status CheckIntRange(const std::string& field, int v, int lo, int hi) {
  if (v < lo || v > hi) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": must be in [", lo, ", ", hi, "], got ", v));
  }
  return absl::OkStatus();
}

Eigen::VectorXd OrDefault(const Eigen::VectorXd& v, int size, double value) {
  return v.size() == 0 ? Eigen::VectorXd::Constant(size, value) : v;
}

absl::Status CheckFiniteMatrix(const std::string& field, const Eigen::MatrixXd& m) {
  if (!m.allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": must be finite"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status NmpcOptions::Validate(int ny, int nu) const {
  if (ny < 1) return absl::InvalidArgumentError(absl::StrCat("ny: must be >= 1, got ", ny));
  if (nu < 1) return absl::InvalidArgumentError(absl::StrCat("nu: must be >= 1, got ", nu));
  FMPC_RETURN_IF_ERROR(CheckIntRange("horizon", horizon, 1, kMaxHorizon));
  FMPC_RETURN_IF_ERROR(CheckIntRange("control_horizon", control_horizon, 1, horizon));
  if (!(observer.state >= 0.0 && observer.state <= 1.0 && observer.disturbance > 0.0 &&
        observer.disturbance <= 1.0 && observer.state + observer.disturbance <= 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "observer: state gain in [0, 1], disturbance gain in (0, 1], sum <= 1; got state ",
        observer.state, ", disturbance ", observer.disturbance));
  }
  FMPC_RETURN_IF_ERROR(CheckSize("output_weight", output_weight, ny, "ny"));
  FMPC_RETURN_IF_ERROR(CheckNonNegative("output_weight", output_weight));
  FMPC_RETURN_IF_ERROR(CheckSize("move_weight", move_weight, nu, "nu"));
  FMPC_RETURN_IF_ERROR(CheckNonNegative("move_weight", move_weight));
  FMPC_RETURN_IF_ERROR(CheckSize("u_min", u_min, nu, "nu"));
  FMPC_RETURN_IF_ERROR(CheckSize("u_max", u_max, nu, "nu"));
  FMPC_RETURN_IF_ERROR(CheckNotNan("u_min", u_min));
  FMPC_RETURN_IF_ERROR(CheckNotNan("u_max", u_max));
  for (Eigen::Index i = 0; i < u_min.size(); ++i) {
    if (u_min[i] == kInf) return Invalid(absl::StrCat("u_min[", i, "]"), "< +inf", u_min[i]);
  }
  for (Eigen::Index i = 0; i < u_max.size(); ++i) {
    if (u_max[i] == -kInf) return Invalid(absl::StrCat("u_max[", i, "]"), "> -inf", u_max[i]);
  }
  FMPC_RETURN_IF_ERROR(CheckOrdered("u_min", u_min, "u_max", u_max));
  FMPC_RETURN_IF_ERROR(CheckSize("du_max", du_max, nu, "nu"));
  for (Eigen::Index i = 0; i < du_max.size(); ++i) {
    if (std::isnan(du_max[i]) || du_max[i] <= 0.0) {
      return Invalid(absl::StrCat("du_max[", i, "]"), "> 0 (or +inf)", du_max[i]);
    }
  }
  const SoftOutputLimits& s = soft_limits;
  FMPC_RETURN_IF_ERROR(CheckSize("soft_limits.y_min", s.y_min, ny, "ny"));
  FMPC_RETURN_IF_ERROR(CheckSize("soft_limits.y_max", s.y_max, ny, "ny"));
  FMPC_RETURN_IF_ERROR(CheckNotNan("soft_limits.y_min", s.y_min));
  FMPC_RETURN_IF_ERROR(CheckNotNan("soft_limits.y_max", s.y_max));
  FMPC_RETURN_IF_ERROR(CheckOrdered("soft_limits.y_min", s.y_min, "soft_limits.y_max", s.y_max));
  FMPC_RETURN_IF_ERROR(CheckSize("soft_limits.linear_weight", s.linear_weight, ny, "ny"));
  FMPC_RETURN_IF_ERROR(CheckNonNegative("soft_limits.linear_weight", s.linear_weight));
  FMPC_RETURN_IF_ERROR(CheckSize("soft_limits.quadratic_weight", s.quadratic_weight, ny, "ny"));
  FMPC_RETURN_IF_ERROR(CheckNonNegative("soft_limits.quadratic_weight", s.quadratic_weight));
  FMPC_RETURN_IF_ERROR(CheckIntRange("max_iterations", max_iterations, 1, 10000));
  if (solver != MoveSolver::kIpopt && hessian != HessianApproximation::kGaussNewton) {
    return absl::InvalidArgumentError(
        "hessian: the SQP solver uses the Gauss-Newton Hessian; limited-memory needs Ipopt");
  }
  FMPC_RETURN_IF_ERROR(CheckIntRange("stall_iterations", stall_iterations, 0, 10000));
  FMPC_RETURN_IF_ERROR(CheckRange("tolerance", tolerance, 0.0, 1.0, true));
  FMPC_RETURN_IF_ERROR(
      CheckRange("acceptable_tolerance", acceptable_tolerance, tolerance, 1.0, false));
  FMPC_RETURN_IF_ERROR(CheckRange("time_budget_s", time_budget_s, 0.0, 3600.0, true));
  FMPC_RETURN_IF_ERROR(
      CheckRange("full_solve_time_fraction", full_solve_time_fraction, 0.0, 1.0, true));
  FMPC_RETURN_IF_ERROR(
      CheckIntRange("relaxed.control_horizon", relaxed.control_horizon, 1, kMaxHorizon));
  FMPC_RETURN_IF_ERROR(
      CheckRange("relaxed.move_weight_factor", relaxed.move_weight_factor, 0.0, 1e12, true));
  FMPC_RETURN_IF_ERROR(
      CheckRange("relaxed.move_weight_floor", relaxed.move_weight_floor, 0.0, 1e12, false));
  FMPC_RETURN_IF_ERROR(CheckIntRange("relaxed.max_iterations", relaxed.max_iterations, 1, 10000));
  FMPC_RETURN_IF_ERROR(CheckRange("relaxed.tolerance", relaxed.tolerance, 0.0, 1.0, true));
  return absl::OkStatus();
}

absl::StatusOr<MoveProblem> MoveProblem::Create(const Predictor& predictor,
                                                const NmpcOptions& options,
                                                const NmpcRequest& request,
                                                const Eigen::MatrixXd& bias,
                                                const Variant& variant) {
  FMPC_RETURN_IF_ERROR(options.Validate(predictor.ny(), predictor.nu()));
  MoveProblem p;
  p.predictor_ = &predictor;
  p.ny_ = predictor.ny();
  p.nu_ = predictor.nu();
  p.n0_ = options.horizon;
  p.nc_ = variant.control_horizon > 0 ? std::min(variant.control_horizon, options.horizon)
                                      : options.control_horizon;
  FMPC_RETURN_IF_ERROR(p.TakeRequest(request, bias));
  p.SetInputBounds(options, variant);
  p.SetSoftLimits(options.soft_limits);
  p.SetMoveDirections();
  return p;
}

absl::Status MoveProblem::TakeRequest(const NmpcRequest& request, const Eigen::MatrixXd& bias) {
  const int ny = ny_;
  const int nu = nu_;
  const History& h = request.history;
  if (h.y.rows() != ny) {
    return absl::InvalidArgumentError(
        absl::StrCat("history.y: must have ", ny, " rows (ny), got ", h.y.rows()));
  }
  if (h.y.cols() < 1) return absl::InvalidArgumentError("history.y: must have y_k (>= 1 column)");
  if (h.u.rows() != nu && h.u.cols() > 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("history.u: must have ", nu, " rows (nu), got ", h.u.rows()));
  }
  FMPC_RETURN_IF_ERROR(CheckFiniteMatrix("history.y", h.y));
  FMPC_RETURN_IF_ERROR(CheckFiniteMatrix("history.u", h.u));
  if (request.last_input.size() != 0) {
    if (request.last_input.size() != nu) {
      return absl::InvalidArgumentError(absl::StrCat(
          "last_input: must have ", nu, " elements (nu), got ", request.last_input.size()));
    }
    FMPC_RETURN_IF_ERROR(CheckFiniteMatrix("last_input", request.last_input));
    u_prev_ = request.last_input;
  } else {
    if (h.u.cols() < 1) {
      return absl::InvalidArgumentError(
          "last_input: required when history.u has no columns (input order 0)");
    }
    u_prev_ = h.u.col(h.u.cols() - 1);
  }
  const Eigen::MatrixXd& ys = request.setpoint;
  if (ys.rows() != ny || (ys.cols() != 1 && ys.cols() != n0_)) {
    return absl::InvalidArgumentError(absl::StrCat("setpoint: must be ", ny, " x ", n0_,
                                                   " (ny x horizon) or ", ny, " x 1, got ",
                                                   ys.rows(), " x ", ys.cols()));
  }
  FMPC_RETURN_IF_ERROR(CheckFiniteMatrix("setpoint", ys));
  setpoint_ = ys.cols() == 1 ? Eigen::MatrixXd(ys.replicate(1, n0_)) : ys;
  if (bias.size() != 0 && (bias.rows() != ny || (bias.cols() != 1 && bias.cols() != n0_))) {
    return absl::InvalidArgumentError(absl::StrCat("bias: must be ", ny, " x 1 or ", ny, " x ", n0_,
                                                   ", got ", bias.rows(), " x ", bias.cols()));
  }
  FMPC_RETURN_IF_ERROR(CheckFiniteMatrix("bias", bias));
  if (bias.size() == 0) {
    bias_ = Eigen::MatrixXd::Zero(ny, n0_);
  } else if (bias.cols() == 1) {
    bias_ = bias.replicate(1, n0_);
  } else {
    bias_ = bias;
  }
  history_ = h;
  return absl::OkStatus();
}

// Weights and bounds with their documented defaults.
void MoveProblem::SetInputBounds(const NmpcOptions& options, const Variant& variant) {
  const int ny = ny_;
  const int nu = nu_;
  q_ = OrDefault(options.output_weight, ny, 1.0);
  r_ = variant.move_weight.size() == nu ? variant.move_weight
                                        : OrDefault(options.move_weight, nu, 0.0);
  du_max_ = OrDefault(options.du_max, nu, kInf);
  const Eigen::VectorXd u_min = OrDefault(options.u_min, nu, -kInf);
  const Eigen::VectorXd u_max = OrDefault(options.u_max, nu, kInf);
  u_lo_.resize(nu, nc_);
  u_hi_.resize(nu, nc_);
  for (int j = 0; j < nc_; ++j) {
    for (int c = 0; c < nu; ++c) {
      const double reach = (j + 1) * du_max_[c];  // inf when unlimited
      double lo = u_min[c];
      double hi = u_max[c];
      if (u_prev_[c] < lo) lo = std::min(lo, u_prev_[c] + reach);
      if (u_prev_[c] > hi) hi = std::max(hi, u_prev_[c] - reach);
      u_lo_(c, j) = lo;
      u_hi_(c, j) = hi;
    }
  }
}

// One slack per output with any finite limit.
void MoveProblem::SetSoftLimits(const SoftOutputLimits& s) {
  const int ny = ny_;
  y_min_ = OrDefault(s.y_min, ny, -kInf);
  y_max_ = OrDefault(s.y_max, ny, kInf);
  const Eigen::VectorXd w1 = OrDefault(s.linear_weight, ny, 0.0);
  const Eigen::VectorXd w2 = OrDefault(s.quadratic_weight, ny, kDefaultSlackQuadraticWeight);
  std::vector<int> slack_of(ny, -1);
  for (int r = 0; r < ny; ++r) {
    if (std::isfinite(y_min_[r]) || std::isfinite(y_max_[r])) {
      slack_of[r] = static_cast<int>(slack_output_.size());
      slack_output_.push_back(r);
    }
  }
  w1_.resize(num_slacks());
  w2_.resize(num_slacks());
  for (int e = 0; e < num_slacks(); ++e) {
    w1_[e] = w1[slack_output_[e]];
    w2_[e] = w2[slack_output_[e]];
  }
  for (int upper = 1; upper >= 0; --upper) {
    for (int i = 0; i < n0_; ++i) {
      for (int r = 0; r < ny; ++r) {
        const double limit = upper ? y_max_[r] : y_min_[r];
        if (std::isfinite(limit)) soft_rows_.push_back({i, r, slack_of[r], upper == 1});
      }
    }
  }
}

void MoveProblem::SetMoveDirections() {
  const int nu = nu_;
  // u_{k+j} depends on Δu_l for every l ≤ j (and is held after Nc): row nu·j + c of the plan,
  // column nu·l + c of the moves.
  move_directions_.setZero(Eigen::Index{nu} * n0_, num_moves());
  for (int j = 0; j < n0_; ++j) {
    for (int l = 0; l <= std::min(j, nc_ - 1); ++l) {
      for (int c = 0; c < nu; ++c) move_directions_(nu * j + c, nu * l + c) = 1.0;
    }
  }
}

int MoveProblem::num_constraints() const {
  return num_input_rows() + static_cast<int>(soft_rows_.size());
}

void MoveProblem::Bounds(Eigen::VectorXd* x_lo, Eigen::VectorXd* x_hi, Eigen::VectorXd* g_lo,
                         Eigen::VectorXd* g_hi) const {
  x_lo->resize(num_variables());
  x_hi->resize(num_variables());
  for (int j = 0; j < nc_; ++j) {
    for (int c = 0; c < nu_; ++c) {
      (*x_lo)[nu_ * j + c] = -du_max_[c];
      (*x_hi)[nu_ * j + c] = du_max_[c];
    }
  }
  for (int e = 0; e < num_slacks(); ++e) {
    (*x_lo)[num_moves() + e] = 0.0;
    (*x_hi)[num_moves() + e] = kInf;
  }
  g_lo->resize(num_constraints());
  g_hi->resize(num_constraints());
  for (int j = 0; j < nc_; ++j) {
    for (int c = 0; c < nu_; ++c) {
      (*g_lo)[nu_ * j + c] = u_lo_(c, j);
      (*g_hi)[nu_ * j + c] = u_hi_(c, j);
    }
  }
  for (size_t k = 0; k < soft_rows_.size(); ++k) {
    const SoftRow& row = soft_rows_[k];
    const int g = num_input_rows() + static_cast<int>(k);
    (*g_lo)[g] = row.upper ? -kInf : y_min_[row.output];
    (*g_hi)[g] = row.upper ? y_max_[row.output] : kInf;
  }
}

Eigen::MatrixXd MoveProblem::Plan(const Eigen::VectorXd& x) const {
  Eigen::MatrixXd plan(nu_, n0_);
  Eigen::VectorXd u = u_prev_;
  for (int j = 0; j < n0_; ++j) {
    if (j < nc_) u += x.segment(Eigen::Index{nu_} * j, nu_);
    plan.col(j) = u;
  }
  return plan;
}

Eigen::VectorXd MoveProblem::MovesFromPlan(const Eigen::MatrixXd& plan) const {
  Eigen::VectorXd x = Eigen::VectorXd::Zero(num_variables());
  for (int j = 0; j < nc_ && j < plan.cols(); ++j) {
    x.segment(Eigen::Index{nu_} * j, nu_) = j == 0 ? Eigen::VectorXd(plan.col(0) - u_prev_)
                                                   : Eigen::VectorXd(plan.col(j) - plan.col(j - 1));
  }
  return x;
}

absl::Status MoveProblem::Evaluate(const Eigen::VectorXd& x, bool with_derivatives,
                                   Evaluation* ev) const {
  const int nm = num_moves();
  const Eigen::MatrixXd plan = Plan(x);
  // dŷ/dΔu directly: the predictor's derivative along the plan's response to each move.
  Eigen::MatrixXd g;
  FMPC_RETURN_IF_ERROR(
      with_derivatives
          ? predictor_->PredictAlong(history_, plan, move_directions_, &ev->prediction, &g,
                                     &ev->quality)
          : predictor_->Predict(history_, plan, &ev->prediction, nullptr, &ev->quality));
  if (ev->prediction.rows() != ny_ || ev->prediction.cols() != n0_ || !ev->prediction.allFinite()) {
    return absl::InternalError("predictor: returned a non-finite or mis-sized prediction");
  }
  if (with_derivatives &&
      (g.rows() != Eigen::Index{ny_} * n0_ || g.cols() != nm || !g.allFinite())) {
    return absl::InternalError("predictor: returned a non-finite or mis-sized jacobian");
  }
  ev->prediction += bias_;
  const Eigen::MatrixXd err = ev->prediction - setpoint_;
  const Eigen::VectorXd du = x.head(nm);
  const Eigen::VectorXd eps = x.tail(num_slacks());

  double tracking = 0.0;
  for (int i = 0; i < n0_; ++i) tracking += (q_.array() * err.col(i).array().square()).sum();
  double moves = 0.0;
  for (int j = 0; j < nc_; ++j) {
    moves += (r_.array() * du.segment(Eigen::Index{nu_} * j, nu_).array().square()).sum();
  }
  auto penalty = [this](const Eigen::VectorXd& e) {
    return (w1_.array() * e.array() + w2_.array() * e.array().square()).sum();
  };
  ev->objective = tracking + moves + penalty(eps);

  // Constraints, and the smallest slack each soft row needs (for the merit).
  ev->constraints.resize(num_constraints());
  const Eigen::MatrixXd u_plan = plan.leftCols(nc_);
  for (int j = 0; j < nc_; ++j) ev->constraints.segment(Eigen::Index{nu_} * j, nu_) = u_plan.col(j);
  Eigen::VectorXd needed = Eigen::VectorXd::Zero(num_slacks());
  for (size_t k = 0; k < soft_rows_.size(); ++k) {
    const SoftRow& row = soft_rows_[k];
    const double y = ev->prediction(row.output, row.step);
    const double e = eps.size() > 0 ? eps[row.slack] : 0.0;
    ev->constraints[num_input_rows() + static_cast<int>(k)] = row.upper ? y - e : y + e;
    const double violation = row.upper ? y - y_max_[row.output] : y_min_[row.output] - y;
    needed[row.slack] = std::max(needed[row.slack], violation);
  }
  ev->merit = tracking + moves + penalty(needed);
  ev->minimal_slack = std::move(needed);
  if (!with_derivatives) return absl::OkStatus();

  FillDerivatives(x, g, ev);
  return absl::OkStatus();
}

absl::Status MoveProblem::EvaluateSecant(const Eigen::VectorXd& x, const Eigen::VectorXd& step,
                                         Evaluation* ev) const {
  FMPC_RETURN_IF_ERROR(Evaluate(x, false, ev));
  const int nm = num_moves();
  Eigen::MatrixXd g(ny_ * n0_, nm);
  for (int l = 0; l < nm; ++l) {
    Eigen::VectorXd up = x, down = x;
    up[l] += step[l];
    down[l] -= step[l];
    Evaluation at_up, at_down;
    FMPC_RETURN_IF_ERROR(Evaluate(up, false, &at_up));
    FMPC_RETURN_IF_ERROR(Evaluate(down, false, &at_down));
    const Eigen::MatrixXd difference = (at_up.prediction - at_down.prediction) / (2.0 * step[l]);
    g.col(l) = difference.reshaped();
  }
  FillDerivatives(x, g, ev);
  return absl::OkStatus();
}

void MoveProblem::FillDerivatives(const Eigen::VectorXd& x, const Eigen::MatrixXd& g,
                                  Evaluation* ev) const {
  const int nm = num_moves();
  const Eigen::MatrixXd err = ev->prediction - setpoint_;
  const Eigen::VectorXd du = x.head(nm);
  const Eigen::VectorXd eps = x.tail(num_slacks());
  ev->max_sensitivity = g.size() > 0 ? g.cwiseAbs().maxCoeff() : 0.0;
  Eigen::VectorXd weighted(ny_ * n0_);
  for (int i = 0; i < n0_; ++i) {
    weighted.segment(Eigen::Index{ny_} * i, ny_) = 2.0 * q_.cwiseProduct(err.col(i));
  }
  ev->gradient.resize(num_variables());
  ev->gradient.head(nm) = g.transpose() * weighted;
  for (int j = 0; j < nc_; ++j) {
    ev->gradient.segment(Eigen::Index{nu_} * j, nu_) +=
        2.0 * r_.cwiseProduct(du.segment(Eigen::Index{nu_} * j, nu_));
  }
  ev->gradient.tail(num_slacks()) = w1_ + 2.0 * w2_.cwiseProduct(eps);

  Eigen::MatrixXd qg(ny_ * n0_, nm);
  for (int i = 0; i < n0_; ++i) {
    qg.middleRows(Eigen::Index{ny_} * i, ny_) =
        q_.asDiagonal() * g.middleRows(Eigen::Index{ny_} * i, ny_);
  }
  ev->gauss_newton_hessian.setZero(num_variables(), num_variables());
  ev->gauss_newton_hessian.topLeftCorner(nm, nm) = 2.0 * g.transpose() * qg;
  for (int j = 0; j < nc_; ++j) {
    for (int c = 0; c < nu_; ++c) ev->gauss_newton_hessian(nu_ * j + c, nu_ * j + c) += 2.0 * r_[c];
  }
  for (int e = 0; e < num_slacks(); ++e) {
    ev->gauss_newton_hessian(nm + e, nm + e) = 2.0 * w2_[e];
  }

  ev->constraint_jacobian.setZero(num_constraints(), num_variables());
  for (int j = 0; j < nc_; ++j) {
    for (int l = 0; l <= j; ++l) {
      ev->constraint_jacobian.block(Eigen::Index{nu_} * j, Eigen::Index{nu_} * l, nu_, nu_)
          .setIdentity();
    }
  }
  for (size_t k = 0; k < soft_rows_.size(); ++k) {
    const SoftRow& row = soft_rows_[k];
    const int gr = num_input_rows() + static_cast<int>(k);
    ev->constraint_jacobian.row(gr).head(nm) = g.row(ny_ * row.step + row.output);
    ev->constraint_jacobian(gr, nm + row.slack) = row.upper ? -1.0 : 1.0;
  }
}

bool MoveProblem::IsHardFeasible(const Eigen::VectorXd& x, double tolerance) const {
  if (x.size() != num_variables() || !x.allFinite()) return false;
  auto tol = [tolerance](double bound) {
    return tolerance * std::max(1.0, std::isfinite(bound) ? std::abs(bound) : 1.0);
  };
  Eigen::VectorXd u = u_prev_;
  for (int j = 0; j < nc_; ++j) {
    for (int c = 0; c < nu_; ++c) {
      const double d = x[nu_ * j + c];
      if (std::abs(d) > du_max_[c] + tol(du_max_[c])) return false;
      u[c] += d;
      if (u[c] < u_lo_(c, j) - tol(u_lo_(c, j)) || u[c] > u_hi_(c, j) + tol(u_hi_(c, j))) {
        return false;
      }
    }
  }
  for (int e = 0; e < num_slacks(); ++e) {
    if (x[num_moves() + e] < -tolerance) return false;
  }
  return true;
}

Eigen::VectorXd MoveProblem::Project(const Eigen::VectorXd& x) const {
  Eigen::VectorXd out = x;
  Eigen::VectorXd u = u_prev_;
  for (int j = 0; j < nc_; ++j) {
    for (int c = 0; c < nu_; ++c) {
      double d = std::isfinite(x[nu_ * j + c]) ? x[nu_ * j + c] : 0.0;
      const double lo = std::max(u_lo_(c, j), u[c] - du_max_[c]);
      const double hi = std::min(u_hi_(c, j), u[c] + du_max_[c]);
      // lo <= hi always holds with the reachability-widened bounds; the guard keeps a
      // rounding-level crossing from producing a move outside the rate band.
      const double target = std::clamp(u[c] + d, std::min(lo, hi), std::max(lo, hi));
      d = std::clamp(target - u[c], -du_max_[c], du_max_[c]);
      out[nu_ * j + c] = d;
      u[c] += d;
    }
  }
  for (int e = 0; e < num_slacks(); ++e) {
    const double v = x[num_moves() + e];
    out[num_moves() + e] = std::isfinite(v) ? std::max(0.0, v) : 0.0;
  }
  return out;
}

}  // namespace fmpc
