// The plant interface: one ODE model, one simulator.
//
// A PlantModel is the physics, and nothing else: xdot = f(x, u, d) with named, ranged tags for
// states x, inputs u, outputs y = g(x, u, d) and disturbances d, plus settable named parameters.
// It is pure (no integrator, no noise, no I/O) and const-callable from several threads, so a
// physical-model predictor can integrate the same right-hand side with CVODES forward
// sensitivities: pass the planned input as the sensitivity parameters and call Rhs() from its own
// CVRhsFn (see column.h for the banded structure it may exploit).
//
// A Plant is the simulated process: it owns a model, a CVODES BDF integrator, the state and the
// clock, and adds seeded Gaussian measurement noise. Step(u, d, Ts) holds u and d constant over
// the sample (zero-order hold), as a DCS output card would.
//
// Units: each model's tags carry their units; time is in the model's time_unit() ("s" for the
// SISO CSTR, "min" for the jacketed CSTR and the column). Noise is a percentage of each output's
// engineering span: σ_i = noise_percent/100 · (hi_i − lo_i).
//
// Errors: INVALID_ARGUMENT for wrong sizes, non-finite values or bad options (the message names
// the argument); NOT_FOUND for an unknown parameter name; INTERNAL when CVODES fails (the message
// carries the CVODES flag and the model's reason, if it gave one).
//
// Thread-safety: PlantModel const methods may run concurrently. A Plant is not thread-safe.
#ifndef FMPC_PLANTS_PLANT_H_
#define FMPC_PLANTS_PLANT_H_

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace fmpc {

// A named signal with its unit and engineering range [lo, hi] (used for scaling, noise and the
// 2 %-of-span settling band).
struct Tag {
  std::string name;
  std::string unit;
  double lo = 0.0;
  double hi = 1.0;
  double span() const { return hi - lo; }
};

// Hard input limits and the largest move per sample period, in input units.
struct InputConstraints {
  Eigen::VectorXd u_min;
  Eigen::VectorXd u_max;
  Eigen::VectorXd du_max;  // per sample, > 0

  // Clamps `u` to the bounds and to |u − u_prev| ≤ du_max. Sizes must match (asserted).
  Eigen::VectorXd Apply(const Eigen::VectorXd& u, const Eigen::VectorXd& u_prev) const;
};

// How the state Jacobian ∂f/∂x is laid out, for the CVODES linear solver.
struct JacobianStructure {
  enum class Kind { kDense, kBanded };
  Kind kind = Kind::kDense;
  int upper = 0;  // half-bandwidths, for kBanded
  int lower = 0;
};

class PlantModel {
 public:
  virtual ~PlantModel() = default;

  // "cstr", "jacketed_cstr", "column".
  virtual std::string_view name() const = 0;
  virtual std::string_view time_unit() const = 0;

  virtual const std::vector<Tag>& states() const = 0;
  virtual const std::vector<Tag>& inputs() const = 0;
  virtual const std::vector<Tag>& outputs() const = 0;
  virtual const std::vector<Tag>& disturbances() const = 0;
  int nx() const { return static_cast<int>(states().size()); }
  int nu() const { return static_cast<int>(inputs().size()); }
  int ny() const { return static_cast<int>(outputs().size()); }
  int nd() const { return static_cast<int>(disturbances().size()); }

  // The paper's operating point.
  virtual Eigen::VectorXd nominal_input() const = 0;
  virtual Eigen::VectorXd nominal_disturbance() const = 0;
  virtual InputConstraints input_constraints() const = 0;
  // The sample period the paper's examples use (PLANTS.md), in time_unit().
  virtual double default_sample_period() const = 0;
  virtual JacobianStructure jacobian_structure() const { return {}; }

  // xdot = f(x, u, d); arrays of nx, nu, nd and nx doubles. Never throws. Returns OK, or
  // OUT_OF_RANGE when x is outside the model's domain (a recoverable failure: CVODES retries
  // with a smaller step), or another code for a fatal failure. The message says why.
  virtual absl::Status Rhs(const double* x, const double* u, const double* d,
                           double* xdot) const noexcept = 0;
  // y = g(x, u, d) (noise-free).
  virtual void Outputs(const double* x, const double* u, const double* d,
                       double* y) const noexcept = 0;
  // A starting point for the steady-state solve at (u, d).
  virtual Eigen::VectorXd InitialGuess(const Eigen::VectorXd& u,
                                       const Eigen::VectorXd& d) const = 0;

  // Named model constants (e.g. "tau", "murphree_efficiency"), settable for what-if and
  // wrong-model studies. Disturbances (A_i, C_Af, x_F) are not parameters: pass them as d.
  virtual std::vector<std::string> parameter_names() const = 0;
  virtual absl::StatusOr<double> parameter(std::string_view name) const = 0;
  virtual absl::Status SetParameter(std::string_view name, double value) = 0;

  virtual std::unique_ptr<PlantModel> Clone() const = 0;

  // Checked Eigen conveniences over Rhs()/Outputs(): INVALID_ARGUMENT for wrong sizes or
  // non-finite entries.
  absl::StatusOr<Eigen::VectorXd> Derivatives(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                                              const Eigen::VectorXd& d) const;
  absl::StatusOr<Eigen::VectorXd> OutputsOf(const Eigen::VectorXd& x, const Eigen::VectorXd& u,
                                            const Eigen::VectorXd& d) const;
  // INVALID_ARGUMENT unless u has nu() and d has nd() finite entries.
  absl::Status ValidateInputs(const Eigen::VectorXd& u, const Eigen::VectorXd& d) const;
};

// ∂f/∂x at (x, u, d) by central differences (steps scaled by the state spans). For
// eigenvalue checks and the steady-state Newton; the integrator uses CVODES' own.
absl::StatusOr<Eigen::MatrixXd> StateJacobian(const PlantModel& model, const Eigen::VectorXd& x,
                                              const Eigen::VectorXd& u, const Eigen::VectorXd& d);

struct PlantOptions {
  double rtol = 1e-7;
  // Absolute tolerance per state = atol_fraction · state span.
  double atol_fraction = 1e-9;
  long max_steps_per_sample = 100000;
  // Use the model's JacobianStructure (banded for the column) or force dense.
  bool force_dense_jacobian = false;
  double noise_percent = 0.0;  // σ as % of each output's span; 0 = noise-free
  uint64_t seed = 1;

  absl::Status Validate() const;
};

// Integration counters since Create() (for benchmarks and reports).
struct PlantCounters {
  long steps = 0;
  long rhs_evaluations = 0;
  long jacobian_evaluations = 0;
  long samples = 0;
};

class Plant {
 public:
  // Takes ownership of `model`. The state starts at model->InitialGuess(nominal u, nominal d);
  // call InitializeAtSteadyState or SetState before stepping.
  static absl::StatusOr<std::unique_ptr<Plant>> Create(std::unique_ptr<PlantModel> model,
                                                       const PlantOptions& options = {});
  ~Plant();
  Plant(const Plant&) = delete;
  Plant& operator=(const Plant&) = delete;

  const PlantModel& model() const { return *model_; }
  // Changing parameters takes effect at the next Step().
  PlantModel& mutable_model() { return *model_; }

  // Sets the state and the clock (resets the integrator). INVALID_ARGUMENT on size/NaN.
  absl::Status SetState(const Eigen::VectorXd& x, double t = 0.0);
  // Solves the steady state at (u, d) (steady_state.h) and starts there at time t.
  absl::Status InitializeAtSteadyState(const Eigen::VectorXd& u, const Eigen::VectorXd& d,
                                       double t = 0.0);

  // Integrates over [t, t + ts] with u and d held. u is saturated to the input bounds (an
  // actuator cannot go further); rate limits are the caller's business (closed_loop.h applies
  // them). Errors: INVALID_ARGUMENT (sizes, NaN, ts ≤ 0), INTERNAL (integrator failure; the state
  // is left at the last good point).
  absl::Status Step(const Eigen::VectorXd& u, const Eigen::VectorXd& d, double ts);

  const Eigen::VectorXd& state() const { return x_; }
  double time() const { return t_; }
  // The input and disturbance of the last Step() (nominal before the first).
  const Eigen::VectorXd& applied_input() const { return u_; }
  const Eigen::VectorXd& applied_disturbance() const { return d_; }

  Eigen::VectorXd TrueOutputs() const;
  // TrueOutputs() plus N(0, σ_i²) noise; advances the noise generator.
  Eigen::VectorXd Measure();
  // INVALID_ARGUMENT if percent < 0 or non-finite.
  absl::Status SetNoise(double percent, uint64_t seed);

  const PlantCounters& counters() const { return counters_; }

 private:
  struct Integrator;  // CVODES handles (sundials_handles.h), hidden from users of this header
  Plant(std::unique_ptr<PlantModel> model, const PlantOptions& options);
  absl::Status BuildIntegrator();

  std::unique_ptr<PlantModel> model_;
  PlantOptions options_;
  Eigen::VectorXd x_, u_, d_;
  double t_ = 0.0;
  bool needs_reinit_ = true;
  std::mt19937_64 rng_;
  std::unique_ptr<Integrator> integrator_;
  PlantCounters counters_;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_PLANT_H_
