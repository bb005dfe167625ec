// Scenarios as data: the disturbance and set-point schedules, noise, duration, seed and sample
// period of every figure of the paper (Figs. 7–14) and of the identification runs, so that one
// runner (closed_loop.h) and one CLI reproduce them all.
//
// Conventions: times in the plant's time unit, measured from the start of the run (t = 0, the
// plant at steady state). A ScheduledStep sets entry `index` to `value` (absolute, engineering
// units) from `time` on; a step at time t acts on the sample interval that starts at t.
// Set points of outputs that are not controlled stay at their initial values.
//
// Figure scenarios (PLANTS.md; durations and step times are this project's choice):
//   fig7   cstr, A_i 1 → 1.05 at t = 0, set point R = 0.505, 1500 s
//   fig8   fig7 with 8 % measurement noise
//   fig9   jacketed_cstr, C_Af 1 → 1.05 (+5 %) at t = 0, 8 % noise, 10 min
//   fig10  column SISO (x_D ↔ L), x_F 0.3 → 0.2: the run along which predictors built at
//          x_F = 0.3 are compared (the paper's on-line tracking figure), 400 min
//   fig11  column SISO, x_F 0.3 → 0.2, 400 min
//   fig12  column SISO, x_F 0.3 → 0.25, 400 min
//   fig13  column SISO, x_F 0.3 → 0.2, then set point 0.998 → 0.9975 at t = 150 min, 400 min
//   fig14  column MIMO (x_D ↔ L, x_B ↔ V), x_F 0.3 → 0.2, 2 % noise, 400 min
//   heater_setpoint  heater (a user's own plant), set point 50 → 60 °C at t = 0, T_amb 20 → 25 °C
//          at 1500 s, 2 % noise, 3000 s
// Column scenarios start at Table 1's product specification, x_D = 0.998 and x_B = 0.001 (which
// with F x_F = D x_D + B x_B gives Table 1's D = 13 495 gmol/min): reflux and boil-up are
// trimmed to it, see Scenario::trims.
// Identification scenarios (open loop, APRBS on the manipulated inputs; one segment per listed
// disturbance value, each starting from its own steady state):
//   ident_cstr            T_i ± 12 K around 427 K, A_i ∈ {1.0, 1.05}, 2000 samples each
//   ident_jacketed_cstr   q, q_c ± 8 L/min, C_Af ∈ {1.0, 1.05}, 2000 samples each
//   ident_column          L, V ± 3 % around the x_D = 0.998, x_B = 0.001 point, x_F ∈ {0.3, 0.2},
//   1500 min each
//   ident_heater          HIC-201.OP ± 40 % around 50 %, T_amb ∈ {20, 25} °C, 2 % noise, 2000
//                         samples each
//   ident_wiener_hammerstein  FV-301.OP ± 40 % around 50 %, inflow d ∈ {0, 1} V, 1 % noise, 2000
//                         samples each
#ifndef FMPC_PLANTS_SCENARIO_H_
#define FMPC_PLANTS_SCENARIO_H_

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "plants/plant.h"

namespace fmpc {

struct ScheduledStep {
  double time = 0.0;
  int index = 0;
  double value = 0.0;
};

// Before the run, adjust input `input` so that output `output` sits at `target` at the initial
// steady state. Several trims are solved together (Newton with a Broyden-updated Jacobian on
// steady states; mole fractions in logit coordinates); the other inputs stay as given.
struct Trim {
  int input = 0;
  int output = 0;
  double target = 0.0;
};

// Open-loop amplitude-modulated PRBS (prbs.h) on the manipulated inputs.
struct Excitation {
  Eigen::VectorXd amplitude;  // per manipulated input, input units
  double min_amplitude_fraction = 0.2;
  int min_hold = 3;
  int max_hold = 15;
  uint64_t seed = 1;
  int disturbance_index = 0;
  std::vector<double> disturbance_values;  // one segment per value
  double segment_duration = 0.0;           // plant time units
};

struct Scenario {
  std::string name;
  std::string description;
  std::string plant;  // plant_registry.h name
  double duration = 0.0;
  double sample_period = 0.0;
  double noise_percent = 0.0;           // σ as % of each output's span
  uint64_t seed = 1;                    // noise seed
  Eigen::VectorXd initial_input;        // empty = the model's nominal input
  Eigen::VectorXd initial_disturbance;  // empty = the model's nominal disturbance
  std::vector<Trim> trims;
  Eigen::VectorXd initial_setpoint;  // empty = the outputs at the initial steady state
  std::vector<ScheduledStep> disturbance_steps;
  std::vector<ScheduledStep> setpoint_steps;
  // Loop pairing: controlled_outputs[i] is paired with manipulated_inputs[i] (decentralized
  // PID uses the pairs; an NMPC may use all of them jointly). Inputs not listed are held.
  std::vector<int> controlled_outputs;
  std::vector<int> manipulated_inputs;
  std::optional<Excitation> excitation;  // identification scenarios only

  int samples() const;  // round(duration / sample_period)
  // INVALID_ARGUMENT naming the field: sizes against the model, indices, times, pairing.
  absl::Status Validate(const PlantModel& model) const;
};

// NOT_FOUND (listing the names) for an unknown scenario.
absl::StatusOr<Scenario> FindScenario(std::string_view name);
std::vector<std::string> ScenarioNames();

// The schedule evaluated at time t, starting from `initial`.
Eigen::VectorXd ValueAt(const std::vector<ScheduledStep>& steps, const Eigen::VectorXd& initial,
                        double t);
// The time of the last disturbance or set-point event (0 if none): settling is measured from it.
double LastEventTime(const Scenario& s);

}  // namespace fmpc

#endif  // FMPC_PLANTS_SCENARIO_H_
