// The physical-model predictor: the plant's own ODEs (plant.h's PlantModel::Rhs) integrated by
// CVODES over the horizon, behind the NMPC's fmpc::Predictor contract (core/nmpc/predictor.h). It
// is the Economou, Morari & Palsson (1986) baseline of the paper (docs/DESIGN.md §6): an NMPC that
// knows the equations, possibly with a WRONG parameter or disturbance on purpose (Fig. 13's
// baseline is built at x_F = 0.3 while the plant runs at 0.2; the CSTR baseline at A_i = 1.00 while
// the plant runs at 1.05), corrected by the NMPC's eq. 7 bias.
//
// Prediction. From the internal state estimate x̂_k, the planned inputs u_k … u_{k+N−1} are held
// over one sample period each (zero-order hold, as Plant::Step does) with the model's
// disturbance d held; ŷ_{k+1+i} = g(x̂(t_{k+1+i}), u_{k+i}, d).
//
// Jacobian. CVODES forward sensitivities, segment by segment (every segment restarts CVODES at
// the input discontinuity), the right-hand side's sensitivities by CVODES' centered difference
// quotients (the held input sits in the parameter array; vectors that are not w.r.t. the input
// ride on dummy parameters f never reads). dx_j = ∂x_j/∂[u_0 … u_{j−1}] (nx × nu·j) is carried
// from segment to segment by one of two exact routes, chosen per segment (SensitivityRoute):
//   inputs            integrate dx_j's nu·j columns through segment j as sensitivity vectors
//                     (ṡ = f_x s), plus nu vectors for u_j started at zero (ṡ = f_x s + f_u):
//                     nu·(j+1) vectors, only the sensitivities w.r.t. the planned inputs;
//   state transition  nx + nu vectors, Φ_j = ∂x_{j+1}/∂x_j from the identity and
//                     Γ_j = ∂x_{j+1}/∂u_j, then dx_{j+1} = [Φ_j dx_j | Γ_j].
// The default takes the cheaper one per segment (inputs while nu·j ≤ nx): on the 78-state
// column with nu = 2 and N0 = 10 that is 110 vector-segments per Jacobian instead of 800, on
// the 2-state CSTR the state route after the first samples. Then ∂ŷ_{j+1}/∂u_l = C_j dx_{j+1}[l]
// (+ D_j for l = j), with C_j = ∂g/∂x and D_j = ∂g/∂u from central differences of the algebraic
// output map (exact for the plants here, whose outputs are states). docs/RESULTS.md (Fig. 13)
// compares the routes' costs on the column.
//
// Held plans (opt-in, held_after = Nc ≥ 1). fmpc::MoveProblem (core/nmpc/problem.h) plans
// Nc moves and holds the input after them, and uses the Jacobian only through the sums
// Σ_{j ≥ l} ∂ŷ/∂u_j for l < Nc' ≤ Nc (its chain rule through the Δu → u map; the relaxed rung
// has Nc' = 1). For a plan whose columns Nc−1 … N−1 are equal (checked exactly), the predictor
// then carries sensitivities w.r.t. u_0 … u_{Nc−2} one by one and w.r.t. the held tail
// u_{Nc−1} = … = u_{N−1} jointly: nu·min(j+1, Nc) vectors in segment j instead of nu·(j+1)
// (27 instead of 55 vector-segments for the SISO column, N0 = 10, Nc = 3). The tail's derivative
// is reported in column Nc−1 and columns Nc … N−1 are zero: J·δ is exact for every δ held after
// column Nc−1, and so is every sum MoveProblem forms, but the individual columns from Nc−1 on
// are not ∂ŷ/∂u_j. Plans that are not held get the full Jacobian. Use it only under an Nmpc
// whose control_horizon is ≤ Nc (tests/experiments/physical_baseline_test.cc checks the
// gradient against the full Jacobian's).
//
// State. The predictor keeps x̂ (an open-loop internal model, as in internal model control):
// Observe(history) advances x̂ by one sample with the input last applied (the last column of
// history.u). The first Observe starts x̂ at the model's steady state for that input and
// options.initial_disturbance (default: the model's disturbance). Predict starts from the state
// that belongs to the history it is given: the latest observed one, or the one before it (which is
// what fmpc::Nmpc's eq. 7 bias needs for ŷ_{k|k−1}); any other history starts from the latest
// state. Offsets between the model and the plant are left to DisturbanceModel::kBias, or to the
// optional on-line identification (eq. 5) below.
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
#include <atomic>
#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <string>
#include <vector>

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

// How the Jacobian's sensitivities are carried over the horizon (both exact; see the header).
enum class SensitivityRoute {
  kCheapest,         // per segment, whichever integrates fewer vectors (the default)
  kStateTransition,  // nx + nu vectors per segment, chained through Φ_j
  kInputs,           // nu·(j+1) vectors in segment j, carried across the segments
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
  // Forward (one right-hand side per vector) instead of centered (two) difference quotients
  // for the sensitivities' right-hand sides: half the cost, error ~√uround instead of uround^⅔
  // relative — far below rtol ≥ 1e-8 (the column: docs/RESULTS.md, Fig. 13).
  bool sensitivity_forward_differences = false;
  SensitivityRoute sensitivity_route = SensitivityRoute::kCheapest;
  // The NMPC's control horizon Nc, for a cheaper Jacobian of the plans fmpc::MoveProblem sends
  // (0 = off, the full Jacobian always; see "Held plans" above). [0, max_horizon].
  int held_after = 0;
  int max_horizon = 200;  // longest plan accepted
  std::optional<OnlineIdentificationOptions> identify;

  absl::Status Validate(const PlantModel& model) const;
};

// What the predictor did (since Create or ResetCounters): for the cost per NMPC move.
struct PhysicalModelCounters {
  int64_t predictions = 0;           // Predict calls without a Jacobian
  int64_t jacobian_predictions = 0;  // Predict calls with one
  int64_t steps = 0;                 // CVODES steps in the former
  int64_t jacobian_steps = 0;        // CVODES steps in the latter (states and sensitivities)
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
  bool IsSmooth() const override { return true; }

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
  PhysicalModelCounters counters() const;
  void ResetCounters();

  // Integrates `plan` (nu × N) from x with disturbance d; fills the outputs (ny × N), the final
  // state and, if requested, the Jacobian as in predictor.h. Exposed for tests and for the
  // identification; errors as Predict's.
  absl::Status Simulate(const Eigen::VectorXd& x, const Eigen::VectorXd& d,
                        const Eigen::MatrixXd& plan, Eigen::MatrixXd* outputs,
                        Eigen::MatrixXd* jacobian, Eigen::VectorXd* final_state) const;

 private:
  PhysicalModelPredictor(std::unique_ptr<PlantModel> model, PhysicalModelPredictorOptions options);
  absl::Status Identify();
  absl::Status SimulateCounted(const Eigen::VectorXd& x, const Eigen::VectorXd& d,
                               const Eigen::MatrixXd& plan, Eigen::MatrixXd* outputs,
                               Eigen::MatrixXd* jacobian, Eigen::VectorXd* final_state,
                               long* cvode_steps) const;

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
  // Counters (Predict is const and may run concurrently).
  mutable std::atomic<int64_t> predictions_{0}, jacobian_predictions_{0}, steps_{0},
      jacobian_steps_{0};
};

// A PlantModel restricted to some of its inputs and outputs: the other inputs held at fixed
// values (as the runner holds the inputs a SISO loop does not manipulate), the other outputs
// dropped. States, disturbances, parameters and equations are the base model's, unchanged.
// For the physical-model NMPC of a SISO loop on a MIMO plant (Fig. 13: x_D <- L on the column,
// V held): the predictor's Jacobian is then w.r.t. the manipulated input only, half the
// sensitivity vectors of the full (L, V) model.
//
// Thread-safety: as the base model's (Rhs and Outputs are const and keep no state).
class ChannelSubsetModel final : public PlantModel {
 public:
  static constexpr int kMaxBaseChannels = 16;
  // `inputs`, `outputs`: indices into the base model's, in the order wanted (non-empty,
  // distinct); `held`: the base model's full input vector (the entries not in `inputs` are the
  // held values). INVALID_ARGUMENT on bad indices or sizes (the message names the argument).
  static absl::StatusOr<std::unique_ptr<ChannelSubsetModel>> Create(
      std::unique_ptr<PlantModel> base, std::vector<int> inputs, std::vector<int> outputs,
      Eigen::VectorXd held);

  std::string_view name() const override { return base_->name(); }
  std::string_view time_unit() const override { return base_->time_unit(); }
  const std::vector<Tag>& states() const override { return base_->states(); }
  const std::vector<Tag>& inputs() const override { return input_tags_; }
  const std::vector<Tag>& outputs() const override { return output_tags_; }
  const std::vector<Tag>& disturbances() const override { return base_->disturbances(); }
  Eigen::VectorXd nominal_input() const override;
  Eigen::VectorXd nominal_disturbance() const override { return base_->nominal_disturbance(); }
  InputConstraints input_constraints() const override;
  double default_sample_period() const override { return base_->default_sample_period(); }
  JacobianStructure jacobian_structure() const override { return base_->jacobian_structure(); }
  absl::Status Rhs(const double* x, const double* u, const double* d,
                   double* xdot) const noexcept override;
  void Outputs(const double* x, const double* u, const double* d,
               double* y) const noexcept override;
  Eigen::VectorXd InitialGuess(const Eigen::VectorXd& u, const Eigen::VectorXd& d) const override;
  std::vector<std::string> parameter_names() const override { return base_->parameter_names(); }
  absl::StatusOr<double> parameter(std::string_view name) const override {
    return base_->parameter(name);
  }
  absl::Status SetParameter(std::string_view name, double value) override {
    return base_->SetParameter(name, value);
  }
  std::unique_ptr<PlantModel> Clone() const override;

  const std::vector<int>& input_indices() const { return inputs_; }
  const std::vector<int>& output_indices() const { return outputs_; }
  const Eigen::VectorXd& held() const { return held_; }

 private:
  ChannelSubsetModel() = default;
  void FullInput(const double* u, double* full) const;

  std::unique_ptr<PlantModel> base_;
  std::vector<int> inputs_, outputs_;
  Eigen::VectorXd held_;
  std::vector<Tag> input_tags_, output_tags_;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_PHYSICAL_MODEL_PREDICTOR_H_
