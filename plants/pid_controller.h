// Decentralized PID/PI baselines as Controllers (closed_loop.h), and how they are tuned:
// SIMC from FOPDT models identified by simulated step tests, or by minimizing the IAE of the
// scenario itself (core/pid/tuner.h). The tuning used is part of every result.
//
// Loops follow the scenario's pairing: loop i controls output controlled_outputs[i] with input
// manipulated_inputs[i] (for the column, x_D ← L and x_B ← V: the LV configuration).
#ifndef FMPC_PLANTS_PID_CONTROLLER_H_
#define FMPC_PLANTS_PID_CONTROLLER_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/pid/fopdt.h"
#include "core/pid/pid.h"
#include "core/pid/tuner.h"
#include "plants/closed_loop.h"
#include "plants/scenario.h"

namespace fmpc {

struct PidLoop {
  int output = 0;
  int input = 0;
  PidTuning tuning;
};

class MultiLoopPid final : public Controller {
 public:
  // `name` is "pid" or "pi" (reporting only).
  MultiLoopPid(std::string name, std::vector<PidLoop> loops);

  std::string name() const override { return name_; }
  std::string tuning_description() const override;
  // INVALID_ARGUMENT if a loop's indices are outside the model or its tuning is invalid.
  absl::Status Reset(const ControllerContext& context) override;
  absl::StatusOr<Eigen::VectorXd> Move(const ControllerInput& input) override;

  const std::vector<PidLoop>& loops() const { return loops_; }

 private:
  std::string name_;
  std::vector<PidLoop> loops_;
  std::vector<PidController> pids_;
  std::vector<std::string> labels_;
};

enum class PidType { kPi, kPid };

struct StepTestOptions {
  // Step size as a fraction of the input's engineering span; the test steps up and down and
  // averages the two FOPDT fits (the plants are nonlinear).
  double step_fraction = 0.02;
  double duration = 0.0;  // plant time units; 0 = the scenario's duration
};

struct PidDesignOptions {
  PidType type = PidType::kPid;
  // SIMC closed-loop time constant as a multiple of the effective delay θ + Ts/2.
  double tau_c_factor = 1.0;
  StepTestOptions step_test;
  bool tune_by_iae = false;  // refine the SIMC tuning by minimizing the scenario's IAE
  // Added to the IAE cost: travel_weight · Σ_inputs travel / span (0 = pure IAE). Pure IAE
  // drives the column loops into rate-limited chattering; docs/PLANTS.md §6 gives the effect
  // of a weight on fig11.
  double travel_weight = 0.0;
  TunerOptions tuner;
};

struct PidDesign {
  std::vector<PidLoop> loops;
  std::vector<Fopdt> models;  // one per loop, from the step tests
  std::string method;         // "simc" or "simc+iae"
  TunerSummary tuner;         // when tune_by_iae
  // Method, models and tunings in one line per loop.
  std::string ToString(const PlantModel& model) const;
};

// Step tests at the scenario's initial operating point, FOPDT fits and SIMC; optionally the IAE
// refinement on the scenario. Errors: the scenario's, INVALID_ARGUMENT for bad options,
// FAILED_PRECONDITION when a step test shows no usable response.
absl::StatusOr<PidDesign> DesignPid(const Scenario& scenario, const PidDesignOptions& options);

// The sum over controlled outputs of IAE / span (dimensionless × time): the cost the IAE tuning
// minimizes, so that outputs of different units weigh alike.
double ScaledIae(const ClosedLoopResult& result, const PlantModel& model);

}  // namespace fmpc

#endif  // FMPC_PLANTS_PID_CONTROLLER_H_
