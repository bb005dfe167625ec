// Plants and predictors shared by the NMPC tests and benchmarks.
#ifndef FMPC_TESTING_NMPC_TEST_MODELS_H_
#define FMPC_TESTING_NMPC_TEST_MODELS_H_

#include <Eigen/Core>
#include <atomic>
#include <cmath>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "core/autodiff/jet.h"
#include "core/nmpc/linear_predictor.h"
#include "core/nmpc/nmpc.h"
#include "core/nmpc/predictor.h"

namespace fmpc::testing {

// y_{k+1} = 1.5 y_k − 0.7 y_{k−1} + 0.5 u_k + 0.3 u_{k−1} (stable, poles |z| = 0.84).
inline LinearPredictor SisoArx() {
  return LinearPredictor::Create(
             {Eigen::MatrixXd::Constant(1, 1, 1.5), Eigen::MatrixXd::Constant(1, 1, -0.7)},
             {Eigen::MatrixXd::Constant(1, 1, 0.5), Eigen::MatrixXd::Constant(1, 1, 0.3)})
      .value();
}

// A coupled 2×2 plant, n = 0, m = 1.
inline LinearPredictor TwoByTwoArx(Eigen::VectorXd offset = Eigen::VectorXd()) {
  Eigen::MatrixXd a0(2, 2), b0(2, 2), b1(2, 2);
  a0 << 0.8, 0.1, 0.05, 0.7;
  b0 << 0.5, 0.1, 0.2, 0.4;
  b1 << 0.1, 0.0, 0.0, 0.1;
  return LinearPredictor::Create({a0}, {b0, b1}, std::move(offset)).value();
}

// A nonlinear SISO toy, written once on its scalar:
//   y_{k+1} = 0.6 y_k + 0.2 y_{k−1} + 0.5 tanh(u_k) + 0.1 u_{k−1} / (1 + y_k²)
class ToyNonlinearPredictor final : public Predictor {
 public:
  int ny() const override { return 1; }
  int nu() const override { return 1; }
  int output_order() const override { return 1; }
  int input_order() const override { return 1; }

  template <typename T>
  static T Next(const T& y0, const T& y1, const T& u0, const T& u1) {
    using std::tanh;
    return 0.6 * y0 + 0.2 * y1 + 0.5 * tanh(u0) + 0.1 * u1 / (1.0 + y0 * y0);
  }

  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override {
    if (history.y.rows() != 1 || history.y.cols() != 2 || history.u.rows() != 1 ||
        history.u.cols() != 1 || plan.rows() != 1 || plan.cols() < 1) {
      return absl::InvalidArgumentError("toy: wrong sizes");
    }
    const int steps = static_cast<int>(plan.cols());
    using J = Jet<>;
    std::vector<J> u(steps);
    for (int j = 0; j < steps; ++j) u[j] = J::Variable(plan(0, j), j, steps);
    J y1(history.y(0, 0)), y0(history.y(0, 1)), u_prev(history.u(0, 0));
    if (prediction != nullptr) prediction->resize(1, steps);
    if (jacobian != nullptr) jacobian->setZero(steps, steps);
    for (int t = 0; t < steps; ++t) {
      J next = Next<J>(y0, y1, u[t], t == 0 ? u_prev : u[t - 1]);
      if (prediction != nullptr) (*prediction)(0, t) = next.a;
      if (jacobian != nullptr && !next.is_constant()) jacobian->row(t) = next.v.transpose();
      y1 = y0;
      y0 = next;
    }
    if (quality != nullptr) {
      quality->coverage = Eigen::VectorXd::Ones(steps);
      quality->extrapolated_steps = 0;
    }
    return absl::OkStatus();
  }
};

// Wraps a predictor; on demand returns NaN predictions or an error status.
class FailingPredictor final : public ForwardingPredictor {
 public:
  enum class Mode { kHealthy, kNan, kError };
  explicit FailingPredictor(const Predictor* inner) : ForwardingPredictor(inner) {}
  void set_mode(Mode mode) { mode_.store(mode); }

  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override {
    const Mode mode = mode_.load();
    if (mode == Mode::kError) return absl::InternalError("injected predictor failure");
    const absl::Status s =
        ForwardingPredictor::Predict(history, plan, prediction, jacobian, quality);
    if (mode == Mode::kNan && prediction != nullptr) {
      prediction->setConstant(std::nan(""));
    }
    return s;
  }

 private:
  std::atomic<Mode> mode_{Mode::kHealthy};
};

// A plant simulated by a predictor's one-step map, keeping the history window.
class SimulatedPlant {
 public:
  SimulatedPlant(const Predictor* model, Eigen::VectorXd y0, Eigen::VectorXd u0) : model_(model) {
    history_.y = y0.replicate(1, model->output_order() + 1);
    history_.u = u0.replicate(1, model->input_order());
    last_u_ = std::move(u0);
  }
  const History& history() const { return history_; }
  const Eigen::VectorXd& last_input() const { return last_u_; }
  Eigen::VectorXd y() const { return history_.y.col(history_.y.cols() - 1); }

  // Applies u_k, adds `disturbance` to y_{k+1}, and shifts the window.
  void Apply(const Eigen::VectorXd& u, const Eigen::VectorXd& disturbance) {
    Eigen::MatrixXd next;
    const absl::Status s = model_->Predict(history_, u, &next, nullptr, nullptr);
    (void)s;
    Eigen::VectorXd y_next = next.col(0) + disturbance;
    Shift(&history_.y, y_next);
    if (history_.u.cols() > 0) Shift(&history_.u, u);
    last_u_ = u;
  }

 private:
  static void Shift(Eigen::MatrixXd* window, const Eigen::VectorXd& newest) {
    const Eigen::Index c = window->cols();
    if (c > 1) {
      const Eigen::MatrixXd tail = window->rightCols(c - 1);
      window->leftCols(c - 1) = tail;
    }
    window->col(c - 1) = newest;
  }

  const Predictor* model_;
  History history_;
  Eigen::VectorXd last_u_;
};

// N0 = `horizon`, Nc = `control_horizon` and move weight `move_weight` on each of `nu` inputs;
// the rest as NmpcOptions' defaults.
inline NmpcOptions TrackingNmpcOptions(int nu, int horizon, int control_horizon,
                                       double move_weight) {
  NmpcOptions o;
  o.horizon = horizon;
  o.control_horizon = control_horizon;
  o.move_weight = Eigen::VectorXd::Constant(nu, move_weight);
  return o;
}

// TrackingNmpcOptions with |u| <= `u_bound` and |Δu| <= `du_max`.
inline NmpcOptions BoxedNmpcOptions(int nu, int horizon, int control_horizon, double move_weight,
                                    double u_bound, double du_max) {
  NmpcOptions o = TrackingNmpcOptions(nu, horizon, control_horizon, move_weight);
  o.u_min = Eigen::VectorXd::Constant(nu, -u_bound);
  o.u_max = Eigen::VectorXd::Constant(nu, u_bound);
  o.du_max = Eigen::VectorXd::Constant(nu, du_max);
  return o;
}

}  // namespace fmpc::testing

#endif  // FMPC_TESTING_NMPC_TEST_MODELS_H_
