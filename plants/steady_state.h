// Steady state of a PlantModel: f(x, u, d) = 0 for fixed inputs and disturbances.
//
// Method: damped Newton on the right-hand side with a central-difference Jacobian (steps
// scaled by the state spans), the merit being the residual scaled by the state spans. When
// Newton stalls, the state is integrated forward (a Plant with CVODES) for `settle_time` and
// Newton is tried again, up to `max_settle_rounds` times: the plants here are open-loop stable at
// their operating points, so integration is a globally convergent (if slow) fallback.
//
// Options in, summary out: bad options or inputs are a Status; a numerical outcome is in the
// summary (only kConverged is a usable steady state).
#ifndef FMPC_PLANTS_STEADY_STATE_H_
#define FMPC_PLANTS_STEADY_STATE_H_

#include <Eigen/Core>
#include <string>

#include "absl/status/statusor.h"
#include "plants/plant.h"

namespace fmpc {

struct SteadyStateOptions {
  int max_newton_iterations = 40;
  // Converged when max_i |f_i| / span_i ≤ tolerance (per model time unit).
  double residual_tolerance = 1e-11;
  // Forward integration between Newton attempts, in model time units; 0 = 20 000 ×
  // default_sample_period() (long against every plant's slowest time constant).
  double settle_time = 0.0;
  int max_settle_rounds = 3;
  // Start here instead of the model's InitialGuess (empty = use the guess).
  Eigen::VectorXd initial_state;

  absl::Status Validate() const;
};

struct SteadyStateSummary {
  enum class Termination {
    kConverged,       // x is a steady state to the tolerance: usable
    kIterationLimit,  // Newton and settling exhausted: x is the best point, not a steady state
    kFailed,          // the model or integrator failed: x is the last good point
  };
  Termination termination = Termination::kFailed;
  std::string message;
  int newton_iterations = 0;
  int settle_rounds = 0;
  double residual = 0.0;  // max_i |f_i| / span_i at x
  Eigen::VectorXd x;
  Eigen::VectorXd y;  // outputs at x
};

absl::StatusOr<SteadyStateSummary> SolveSteadyState(const PlantModel& model,
                                                    const Eigen::VectorXd& u,
                                                    const Eigen::VectorXd& d,
                                                    const SteadyStateOptions& options = {});

}  // namespace fmpc

#endif  // FMPC_PLANTS_STEADY_STATE_H_
