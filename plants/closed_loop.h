// The in-process closed loop: plant + controller + scenario → trajectories and metrics. The
// Controller interface here is what every controller implements — the PID/PI baselines
// (pid_controller.h), the rule-based and physical-model NMPC — so that one runner compares them.
//
// One sample k (t_k = k·Ts):
//   1. the disturbance and set point in force at t_k are looked up in the scenario;
//   2. the plant is measured: y_k = g(x(t_k)) + noise;
//   3. the controller returns u_k (Move); the runner clamps it to the bounds and the rate
//      limit (counting the clamped samples), and holds inputs that are not manipulated;
//   4. the plant integrates over [t_k, t_k+1] with u_k and d_k held.
// The run starts at the scenario's initial steady state (trimmed if the scenario says so);
// before t = 0 the history is padded with that steady state.
//
// Metrics are computed on the noise-free outputs against the set point, over the samples
// k = 1 … N, for the controlled outputs:
//   IAE = Σ |e_k| Ts,  ISE = Σ e_k² Ts,  ITAE = Σ t_k |e_k| Ts,  max deviation = max |e_k|,
//   settling time = time after the last scenario event until |e| stays within 2 % of the
//   output's span (−1 if it has not settled by the end), input travel = Σ |u_k − u_{k−1}|.
// Units are the plant's: IAE of the SISO CSTR is in (mol/L)·s.
//
// Thread-safety: a run owns its plant; a controller must not be shared by concurrent runs.
#ifndef FMPC_PLANTS_CLOSED_LOOP_H_
#define FMPC_PLANTS_CLOSED_LOOP_H_

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/nmpc/predictor.h"
#include "plants/plant.h"
#include "plants/scenario.h"

namespace fmpc {

// What a controller learns once, before the first move.
struct ControllerContext {
  const PlantModel* model = nullptr;  // tags, ranges and units; not owned; valid during the run
  double sample_period = 0.0;
  std::vector<int> controlled_outputs;  // see Scenario: pairs with manipulated_inputs
  std::vector<int> manipulated_inputs;
  InputConstraints constraints;
  Eigen::VectorXd initial_input;   // u at the initial steady state
  Eigen::VectorXd initial_output;  // noise-free y there
  Eigen::VectorXd initial_setpoint;
};

// What a controller sees at every sample.
struct ControllerInput {
  int k = 0;
  double time = 0.0;  // t_k, plant time unit
  double sample_period = 0.0;
  Eigen::VectorXd y;         // measured y_k (with noise), all ny outputs
  Eigen::VectorXd setpoint;  // r_k, all ny outputs
  // ny × P: r_{k+1} … r_{k+P}, P = Controller::setpoint_preview() (the known schedule).
  Eigen::MatrixXd setpoint_preview;
  Eigen::VectorXd last_u;  // u_{k−1} as applied (after clamping)
  // Measured history in the Predictor layout (core/nmpc/predictor.h): y is ny × (n+1),
  // y_{k−n} … y_k; u is nu × m, u_{k−m} … u_{k−1}; n, m from the controller.
  History history;
};

class Controller {
 public:
  virtual ~Controller() = default;
  // "pid", "pi", "nmpc-fractal", …
  virtual std::string name() const = 0;
  // The tuning in force, printed with every result ("x_D<-L: Kc=…, tauI=…").
  virtual std::string tuning_description() const = 0;
  // History the controller wants in ControllerInput::history (n, m) and set-point preview P.
  virtual int output_order() const { return 0; }
  virtual int input_order() const { return 1; }
  virtual int setpoint_preview() const { return 0; }
  // Called once per run before the first Move. Errors abort the run.
  virtual absl::Status Reset(const ControllerContext& context) = 0;
  // u_k, all nu inputs (entries of inputs that are not manipulated are ignored). An error
  // aborts the run with that status.
  virtual absl::StatusOr<Eigen::VectorXd> Move(const ControllerInput& input) = 0;
};

struct OutputMetrics {
  std::string name;
  double iae = 0.0;
  double ise = 0.0;
  double itae = 0.0;
  double max_deviation = 0.0;
  double settling_time = -1.0;  // −1: not settled
};

struct InputMetrics {
  std::string name;
  double travel = 0.0;
  int clamped_samples = 0;
};

struct Trajectory {
  Eigen::VectorXd t;           // N+1 sample times
  Eigen::MatrixXd y_true;      // ny × (N+1)
  Eigen::MatrixXd y_measured;  // ny × (N+1)
  Eigen::MatrixXd setpoint;    // ny × (N+1)
  Eigen::MatrixXd u;           // nu × (N+1): u_k held over [t_k, t_k+1]; the last column repeats
  Eigen::MatrixXd d;           // nd × (N+1)
};

struct ClosedLoopResult {
  std::string scenario;
  std::string controller;
  std::string tuning;
  Trajectory trajectory;
  std::vector<OutputMetrics> outputs;  // one per controlled output
  std::vector<InputMetrics> inputs;    // one per manipulated input
  double controller_seconds = 0.0;     // wall time inside Move
  double plant_seconds = 0.0;          // wall time inside the plant
};

// The scenario's starting point: steady state at the initial input/disturbance, after the trim.
struct OperatingPoint {
  Eigen::VectorXd u, d, x, y, setpoint;
};
absl::StatusOr<OperatingPoint> InitialOperatingPoint(const Scenario& scenario,
                                                     const PlantModel& model);

// Errors: INVALID_ARGUMENT (scenario invalid for its plant, controller returning a wrong size
// or NaN at sample k), NOT_FOUND (unknown plant), the controller's or the plant's own errors.
absl::StatusOr<ClosedLoopResult> RunClosedLoop(const Scenario& scenario, Controller& controller);

// Same, starting from a given operating point (saves the steady-state solve when a tuner runs
// the same scenario many times).
absl::StatusOr<ClosedLoopResult> RunClosedLoop(const Scenario& scenario, Controller& controller,
                                               const OperatingPoint& start);

// Identification runs: open loop, APRBS on the manipulated inputs, one trajectory per
// excitation disturbance value (each from its own steady state). INVALID_ARGUMENT if the
// scenario has no excitation.
absl::StatusOr<std::vector<Trajectory>> RunIdentification(const Scenario& scenario);

// The metrics above for output row `output` and input row `input` of a trajectory. Exposed for
// tests and for results computed elsewhere.
OutputMetrics ComputeOutputMetrics(const Trajectory& tr, int output, double span,
                                   double event_time);
InputMetrics ComputeInputMetrics(const Trajectory& tr, int input);

}  // namespace fmpc

#endif  // FMPC_PLANTS_CLOSED_LOOP_H_
