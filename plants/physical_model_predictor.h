// The physical-model predictor: the plant's own ODEs (plant.h's PlantModel::Rhs) integrated by
// CVODES over the horizon, behind the NMPC's fmpc::Predictor contract (core/nmpc/predictor.h).
// It is the Economou, Morari & Palsson (1986) baseline of the paper (DESIGN §4): an NMPC that
// knows the equations, possibly with a WRONG parameter or disturbance on purpose (Fig. 13's
// baseline is built at x_F = 0.3 while the plant runs at 0.2; the CSTR baseline at A_i = 1.00
// while the plant runs at 1.05), corrected by the NMPC's eq. 7 bias.
//
// Prediction. From the internal state estimate x̂_k, the planned inputs u_k … u_{k+N−1} are held
// over one sample period each (zero-order hold, as Plant::Step does) with the model's
// disturbance d held; ŷ_{k+1+i} = g(x̂(t_{k+1+i}), u_{k+i}, d).
//
// Jacobian. Per sample segment j, CVODES forward sensitivities give the state-transition
// matrices Φ_j = ∂x_{j+1}/∂x_j (nx × nx) and Γ_j = ∂x_{j+1}/∂u_j (nx × nu): nx + nu sensitivity
// vectors, the first nx started at the identity (initial-condition sensitivities through dummy
// parameters that f does not read), the last nu started at zero, the right-hand side's
// sensitivities by CVODES' centered difference quotients on the input held in the parameter
// array. The horizon Jacobian is the chain ∂x_{i+1}/∂u_l = Φ_i ⋯ Φ_{l+1} Γ_l, then
// ∂ŷ/∂x = C_i and ∂ŷ/∂u = D_i from central differences of the algebraic output map (exact for
// the plants here, whose outputs are states). Why chained instead of nu·N sensitivities over the
// whole horizon: the cost per segment is nx + nu sensitivities independent of N, every segment
// restarts CVODES at the input discontinuity anyway, and the products are exact (semigroup of
// the linearized flow); docs/CONTROL.md compares the two.
//
// State. The predictor keeps x̂ (an open-loop internal model, as in internal model control):
// Observe(history) advances x̂ by one sample with the input last applied (the last column of
// history.u). The first Observe starts x̂ at the model's steady state for that input and
// options.initial_disturbance (default: the model's disturbance). Predict starts from the state that belongs to the history it is given:
// the latest observed one, or the one before it (which is what fmpc::Nmpc's eq. 7 bias needs
// for ŷ_{k|k−1}); any other history starts from the latest state. Offsets between the model
// and the plant are left to DisturbanceModel::kBias, or to the optional on-line identification
// (eq. 5) below.
//
// On-line identification (eq. 5, optional). With `identify` set, Observe re-estimates one
// disturbance entry d[identify->index] as the value that makes the model, run open loop from
// the state of N1 samples ago with the inputs actually applied, best fit the last N1
// measurements in the least-squares sense (Gauss–Newton on the scalar, the derivative by a
// central difference), bounded to [lo, hi]. The state estimate then follows the re-identified
// model.
//
// Orders: output_order() = 0 (only y_k is read: for the bias and the identification),
// input_order() = 1 (u_{k−1}, the input Observe advances with).
//
// Units: the plant model's engineering units and time unit; sample_period in that unit.
//
// Errors: Create returns INVALID_ARGUMENT for bad options (naming the field). Predict returns
// INVALID_ARGUMENT for wrong sizes or non-finite values (naming the argument),
// FAILED_PRECONDITION before the first Observe/SetState, INTERNAL when CVODES fails (with the
// CVODES flag and the model's reason).
//
// Thread-safety: Predict is const and may run concurrently with other Predict calls (each call
// has its own CVODES workspace), but not with Observe, SetState or ResetState.
#ifndef FMPC_PLANTS_PHYSICAL_MODEL_PREDICTOR_H_
#define FMPC_PLANTS_PHYSICAL_MODEL_PREDICTOR_H_

#include <Eigen/Core>
#include <deque>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/nmpc/predictor.h"
#include "plants/plant.h"

namespace fmpc {

// Eq. 5: on-line least-squares estimate of one disturbance entry over N1 past samples.
struct OnlineIdentificationOptions {
  int index = 0;    // which entry of the model's disturbance vector d
  int window = 10;  // N1, samples, [1, 500]
  double lo = 0.0;  // bounds on the estimate (disturbance units), lo < hi
  double hi = 1.0;
  int max_iterations = 5;  // Gauss–Newton steps per Observe
};

struct PhysicalModelPredictorOptions {
  double sample_period = 0.0;  // Ts, model time unit, > 0
  // The model's disturbance d (nd entries; empty = the model's nominal disturbance). Set it to
  // a wrong value on purpose for the wrong-model baseline.
  Eigen::VectorXd disturbance;
  // The disturbance at which the first Observe computes its starting steady state (the plant's
  // operating point before a disturbance event; empty = `disturbance`). The true-model
  // baseline of Fig. 7 starts at the A_i = 1.00 steady state and predicts with A_i = 1.05.
  Eigen::VectorXd initial_disturbance;
  double rtol = 1e-8;            // CVODES relative tolerance, (0, 1e-2]
  double atol_fraction = 1e-10;  // absolute tolerance per state = atol_fraction · state span
  long max_steps_per_sample = 100000;
  // Include the sensitivities in CVODES' local error test. Off by default: the sensitivities'
  // right-hand sides are centered difference quotients with noise ≈ uround/√rtol, which an error
  // test at rtol below ~1e-9 cannot pass; without it the sensitivities ride on the state's steps
  // (staggered corrector converged), accurate to ~1e-7 relative at the default rtol.
  bool sensitivity_error_control = false;
  int max_horizon = 200;  // longest plan accepted
  std::optional<OnlineIdentificationOptions> identify;

  absl::Status Validate(const PlantModel& model) const;
};

class PhysicalModelPredictor final : public Predictor {
 public:
  // Takes ownership of `model` (clone the plant's and set parameters on it first, e.g.
  // model->SetParameter("tau", 66.0)). Errors: INVALID_ARGUMENT for a null model or bad options.
  static absl::StatusOr<std::unique_ptr<PhysicalModelPredictor>> Create(
      std::unique_ptr<PlantModel> model, PhysicalModelPredictorOptions options);

  int ny() const override { return model_->ny(); }
  int nu() const override { return model_->nu(); }
  int output_order() const override { return 0; }
  int input_order() const override { return 1; }

  // See predictor.h and the contract above. quality->coverage is all ones.
  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override;

  // Advances x̂ by one sample with u_{k−1} = history.u's last column (the first call starts at
  // the model's steady state for that input), runs the eq. 5 identification if configured, and
  // remembers `history` as the one x̂ belongs to. Errors: INVALID_ARGUMENT for wrong sizes or
  // non-finite values, INTERNAL for integrator or steady-state failures (x̂ is then unchanged).
  absl::Status Observe(const History& history) override;

  // Sets x̂ (nx) as the state that belongs to `history`. INVALID_ARGUMENT on sizes or NaN.
  absl::Status SetState(const Eigen::VectorXd& x, const History& history);
  // Forgets x̂ (the next Observe starts at steady state again) and the identification window.
  void ResetState();

  // The model's state at the latest observed sample (empty before the first Observe).
  const Eigen::VectorXd& state() const { return x_now_; }
  // The disturbance the model currently uses (re-estimated by eq. 5 when configured).
  const Eigen::VectorXd& disturbance() const { return d_; }
  const PlantModel& model() const { return *model_; }
  const PhysicalModelPredictorOptions& options() const { return options_; }
  // "physical model cstr, A_i=1.000 (rtol 1e-08)".
  std::string Describe() const;

  // Integrates `plan` (nu × N) from x with disturbance d; fills the outputs (ny × N), the final
  // state and, if requested, the Jacobian as in predictor.h. Exposed for tests and for the
  // identification; errors as Predict's.
  absl::Status Simulate(const Eigen::VectorXd& x, const Eigen::VectorXd& d,
                        const Eigen::MatrixXd& plan, Eigen::MatrixXd* outputs,
                        Eigen::MatrixXd* jacobian, Eigen::VectorXd* final_state) const;

 private:
  PhysicalModelPredictor(std::unique_ptr<PlantModel> model, PhysicalModelPredictorOptions options);
  absl::Status Identify();

  std::unique_ptr<PlantModel> model_;
  PhysicalModelPredictorOptions options_;
  Eigen::VectorXd d_;
  // x̂ at the latest observed sample and at the one before, with the histories they belong to.
  Eigen::VectorXd x_now_, x_prev_;
  std::optional<History> h_now_, h_prev_;
  // Eq. 5 window: the state N1 samples ago, then the inputs applied and outputs measured since.
  struct Sample {
    Eigen::VectorXd x_before;  // x̂ before the input was applied
    Eigen::VectorXd u;         // input applied over the sample
    Eigen::VectorXd y;         // measurement at the end of the sample
  };
  std::deque<Sample> window_;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_PHYSICAL_MODEL_PREDICTOR_H_
