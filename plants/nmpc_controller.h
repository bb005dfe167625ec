// The NMPC as a closed-loop Controller (closed_loop.h): core fmpc::Nmpc (eq. 4, 7) over any
// fmpc::Predictor — raw rules R1, fractal rules χ{S}, the physical model
// (physical_model_predictor.h) or the LTI baseline — so that the runner compares it with PID
// on the same scenario, seed and sample period.
//
// Channels: the predictor's outputs and inputs are the scenario's controlled outputs and
// manipulated inputs, in the pairing order, when its ny/nu equal the pairing sizes; otherwise
// they must equal the plant's full ny/nu (a physical model of the whole plant), and then inputs
// that are not manipulated are pinned at their initial values by zero-width bounds.
//
// One sample: the runner's measured History (in the predictor's orders) is cut to the
// predictor's channels, Predictor::Observe is called with it (the physical model advances its
// state), then Nmpc::OptimizeMove decides u_k with the set point previewed over the horizon
// (the known schedule); the move is returned on the plant's input vector. The last NmpcResult
// is kept for inspection (rung, bias, solver status).
//
// Bounds: empty u_min / u_max / du_max in the NMPC options are filled from the plant's
// InputConstraints at Reset.
//
// Ownership: the predictor is not owned and must outlive the controller. Thread-safety: none
// (one controller per run).
#ifndef FMPC_PLANTS_NMPC_CONTROLLER_H_
#define FMPC_PLANTS_NMPC_CONTROLLER_H_

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/nmpc/nmpc.h"
#include "core/nmpc/predictor.h"
#include "plants/closed_loop.h"

namespace fmpc {

struct NmpcControllerOptions {
  std::string name = "nmpc";  // "nmpc-fractal", "nmpc-true-model", … (reporting)
  // The predictor in words, printed with the tuning ("fractal S joint, local_linear, …").
  std::string predictor_description;
  NmpcOptions nmpc;
  // Called at every Reset (e.g. PhysicalModelPredictor::ResetState). May be empty.
  std::function<void()> on_reset;
  // Sets NmpcOptions::screen_ramps (core/nmpc/problem.h): simple ramp plans screened against
  // the solver's, a guard against the local minima of piecewise-smooth rule predictors.
  bool screen_ramps = false;
};

// Per-run counters (over the Moves since the last Reset).
struct NmpcControllerStats {
  int moves = 0;
  int rung_count[4] = {0, 0, 0, 0};  // kFullSolve … kHoldLastInput
  int solver_iterations = 0;
  int screened_wins = 0;  // samples where a screened ramp beat the solver's plan
  // Moves whose full solve ended CONVERGED (to tol or acceptable_tol; not stalled, not capped).
  int converged_full_solves = 0;
  double max_wall_time_s = 0.0;
};

// One sample's NMPC request: the runner's `input` cut to the predictor's channels (`outputs`,
// `inputs`: the plant index of each), the set point previewed over `horizon` when the runner
// gives that many columns, else held.
NmpcRequest ChannelRequest(const ControllerInput& input, const std::vector<int>& outputs,
                           const std::vector<int>& inputs, int horizon);

// Fills the empty u_min / u_max / du_max of `options` from the plant's constraints, cut to
// `inputs`.
void FillInputBounds(const InputConstraints& constraints, const std::vector<int>& inputs,
                     NmpcOptions* options);

class NmpcController final : public Controller {
 public:
  // `predictor` must not be null. Errors: INVALID_ARGUMENT if the NMPC options fail Validate for
  // the predictor's dimensions.
  static absl::StatusOr<std::unique_ptr<NmpcController>> Create(Predictor* predictor,
                                                                NmpcControllerOptions options);

  std::string name() const override { return options_.name; }
  // "N0=10, Nc=3, Q=[1], R=[1e-05], du_max=[5], disturbance=bias, hessian=gauss-newton;
  //  predictor: …".
  std::string tuning_description() const override;
  int output_order() const override { return predictor_->output_order(); }
  int input_order() const override { return predictor_->input_order(); }
  int setpoint_preview() const override { return options_.nmpc.horizon; }

  // Checks the channels against the plant, fills the bounds, resets the NMPC and calls
  // on_reset. INVALID_ARGUMENT if the predictor's dimensions fit neither the pairing nor the
  // plant.
  absl::Status Reset(const ControllerContext& context) override;
  // Errors: the predictor's Observe error, or OptimizeMove's (malformed request).
  absl::StatusOr<Eigen::VectorXd> Move(const ControllerInput& input) override;

  const std::optional<NmpcResult>& last_result() const { return last_; }
  const NmpcControllerStats& stats() const { return stats_; }

 private:
  NmpcController(Predictor* predictor, NmpcControllerOptions options)
      : predictor_(predictor), options_(std::move(options)) {}

  Predictor* predictor_;
  NmpcControllerOptions options_;
  std::unique_ptr<Nmpc> nmpc_;
  std::vector<int> outputs_;  // plant output index of each predictor output
  std::vector<int> inputs_;   // plant input index of each predictor input
  Eigen::VectorXd initial_input_;
  std::optional<NmpcResult> last_;
  NmpcControllerStats stats_;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_NMPC_CONTROLLER_H_
