// The contract between the NMPC and the models it optimizes over.
//
// A Predictor maps the plant's recent history and a planned input trajectory to predicted
// outputs over the horizon (ŷ_{k+1} … ŷ_{k+N0} of eq. 4), with the exact Jacobian of those
// predictions with respect to the planned inputs. Three families implement it: the raw rule set
// R1 (eq. 8–9), the fractal rule set S (χ{S}, Fig. 3), and the physical model (plants/, CVODES
// with forward sensitivities). The rule predictors are written once, templated on their scalar,
// and produce the Jacobian by running on fmpc::Jet.
//
// Units: everything here is in engineering units (the tags' own units). Rule predictors scale
// internally by the model's engineering ranges.
//
// Time indexing at sample k (the move being decided is u_k):
//   history.y  ny × (n+1)  columns y_{k−n} … y_k   (oldest first, the last column is y_k)
//   history.u  nu × m      columns u_{k−m} … u_{k−1}
//   plan       nu × N0     columns u_k … u_{k+N0−1}
//   prediction ny × N0     columns ŷ_{k+1} … ŷ_{k+N0}
//   jacobian   (ny·N0) × (nu·N0), row ny·i + r = ŷ_{k+1+i}[r], column nu·j + c = u_{k+j}[c]
//              (column-major stacking of prediction and plan).
//
// Thread-safety: Predict is const and may be called from several threads at once unless an
// implementation says otherwise.
#ifndef FMPC_CORE_NMPC_PREDICTOR_H_
#define FMPC_CORE_NMPC_PREDICTOR_H_

#include <Eigen/Core>
#include <limits>

#include "absl/status/status.h"

namespace fmpc {

// The plant's recent past, oldest first (see the indexing above).
struct History {
  Eigen::MatrixXd y;  // ny × (n+1)
  Eigen::MatrixXd u;  // nu × m
};

// What a prediction reports beside the trajectory: how much of it the model really covered.
struct PredictionQuality {
  // Per predicted step, in [0, 1]: the total membership of the firing rules, clipped to 1 (the
  // physical model reports 1). 0 means no rule fired and the step was extrapolated.
  Eigen::VectorXd coverage;
  // Number of steps answered by the nearest-rule fallback (extrapolation).
  int extrapolated_steps = 0;
};

class Predictor {
 public:
  virtual ~Predictor() = default;

  virtual int ny() const = 0;
  virtual int nu() const = 0;
  // Columns of History::y minus one (n) and columns of History::u (m) this predictor needs.
  virtual int output_order() const = 0;
  virtual int input_order() const = 0;

  // Predicts plan.cols() steps. `jacobian` and `quality` may be null. Errors: INVALID_ARGUMENT
  // for wrong sizes or non-finite values (the message names the argument).
  virtual absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                               Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                               PredictionQuality* quality) const = 0;

  // The prediction and its sensitivity along `directions` ((nu·N0) × k, rows indexed as the
  // Jacobian's columns): sensitivity = jacobian · directions, (ny·N0) × k. A move problem needs
  // only nu·Nc such directions (one per move Δu), not the nu·N0 columns of the Jacobian. The
  // default computes the Jacobian and multiplies; a predictor that differentiates on dual
  // numbers overrides it and seeds them with the k directions, which costs k instead of nu·N0
  // derivative components per operation. `quality` may be null; errors as Predict's.
  virtual absl::Status PredictAlong(const History& history, const Eigen::MatrixXd& plan,
                                    const Eigen::MatrixXd& directions, Eigen::MatrixXd* prediction,
                                    Eigen::MatrixXd* sensitivity,
                                    PredictionQuality* quality) const {
    Eigen::MatrixXd jacobian;
    const absl::Status status = Predict(history, plan, prediction, &jacobian, quality);
    if (!status.ok()) return status;
    if (jacobian.cols() != directions.rows()) {
      return absl::InvalidArgumentError("directions: must have nu * plan.cols() rows");
    }
    *sensitivity = jacobian * directions;
    return absl::OkStatus();
  }

  // True when the prediction is continuously differentiable in the plan and the window (no
  // neighbour set or rule firing that switches): what a derivative-based local solver needs to
  // find the optimum the problem has (NmpcOptions::solver, MoveSolver::kAuto). Default: false.
  virtual bool IsSmooth() const { return false; }

  // Called once per sample period with the newest measurement, for predictors that keep state
  // (the physical model's internal state, eq. 5's on-line identification). Default: nothing.
  virtual absl::Status Observe(const History& /*history*/) { return absl::OkStatus(); }
};

// A predictor that wraps another and forwards its dimensions and Predict to it: the base of
// decorators that change one aspect (count calls, inject failures, flatten the Jacobian) and
// keep the rest. PredictAlong is not forwarded: it stays the default over this object's Predict,
// so a decorator's change reaches the solver's derivatives too. `inner` is not owned, must outlive
// this object, and is held const, so Observe is not forwarded: wrap stateless predictors only.
class ForwardingPredictor : public Predictor {
 public:
  explicit ForwardingPredictor(const Predictor* inner) : inner_(inner) {}

  int ny() const override { return inner_->ny(); }
  int nu() const override { return inner_->nu(); }
  int output_order() const override { return inner_->output_order(); }
  int input_order() const override { return inner_->input_order(); }
  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override {
    return inner_->Predict(history, plan, prediction, jacobian, quality);
  }
  bool IsSmooth() const override { return inner_->IsSmooth(); }

 private:
  const Predictor* inner_;
};

// The history half of CheckPredictorArguments, for the calls that take a History alone
// (Observe, a state set from a window).
absl::Status CheckHistory(const Predictor& p, const History& history);

// The argument check of every Predictor::Predict: history.y ny × (n+1), history.u nu × m,
// plan nu × N with 1 ≤ N ≤ max_horizon, all finite. INVALID_ARGUMENT naming the argument.
absl::Status CheckPredictorArguments(const Predictor& p, const History& history,
                                     const Eigen::MatrixXd& plan,
                                     int max_horizon = std::numeric_limits<int>::max());

}  // namespace fmpc

#endif  // FMPC_CORE_NMPC_PREDICTOR_H_
