#include "plants/closed_loop.h"

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "plants/plant_registry.h"
#include "plants/prbs.h"
#include "plants/steady_state.h"

namespace fmpc {

namespace {

using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

absl::StatusOr<SteadyStateSummary> Solve(const PlantModel& model, const Eigen::VectorXd& u,
                                         const Eigen::VectorXd& d, const Eigen::VectorXd& guess) {
  SteadyStateOptions o;
  o.initial_state = guess;
  FMPC_ASSIGN_OR_RETURN(SteadyStateSummary ss, SolveSteadyState(model, u, d, o));
  if (ss.termination != SteadyStateSummary::Termination::kConverged) {
    return absl::FailedPreconditionError(absl::StrCat("steady state: ", ss.message));
  }
  return ss;
}

// Mole fractions near purity respond to the inputs almost linearly in logit(y): run the secant
// there, which converges in a handful of steps where a secant on y itself overshoots.
double TrimScale(const Tag& tag, double y) {
  if (tag.unit == "mol/mol") {
    const double c = std::clamp(y, 1e-12, 1.0 - 1e-12);
    return std::log(c / (1.0 - c));
  }
  return y;
}

// Newton on the steady-state outputs: u[trims[i].input] such that y[trims[i].output] =
// trims[i].target for all i. The Jacobian comes from forward differences once, then Broyden
// updates; steps are limited to 5 % of each input span so that every steady state starts near
// the previous one.
absl::Status ApplyTrims(const std::vector<Trim>& trims, const PlantModel& model,
                        const Eigen::VectorXd& d, Eigen::VectorXd* u, SteadyStateSummary* ss) {
  const int n = static_cast<int>(trims.size());
  const InputConstraints c = model.input_constraints();
  auto residual = [&](const SteadyStateSummary& s) {
    Eigen::VectorXd g(n);
    for (int i = 0; i < n; ++i) {
      const Tag& tag = model.outputs()[trims[i].output];
      g[i] = TrimScale(tag, s.y[trims[i].output]) - TrimScale(tag, trims[i].target);
    }
    return g;
  };
  auto converged = [&](const SteadyStateSummary& s, double tol) {
    for (const Trim& t : trims) {
      if (std::abs(s.y[t.output] - t.target) > tol) return false;
    }
    return true;
  };
  Eigen::VectorXd span(n);
  for (int i = 0; i < n; ++i) span[i] = c.u_max[trims[i].input] - c.u_min[trims[i].input];
  Eigen::VectorXd g = residual(*ss);
  Eigen::MatrixXd jac(n, n);
  auto difference_jacobian = [&]() -> absl::Status {
    for (int j = 0; j < n; ++j) {
      Eigen::VectorXd up = *u;
      up[trims[j].input] += 1e-3 * span[j];
      FMPC_ASSIGN_OR_RETURN(SteadyStateSummary sj, Solve(model, up, d, ss->x));
      jac.col(j) = (residual(sj) - g) / (1e-3 * span[j]);
    }
    return absl::OkStatus();
  };
  FMPC_RETURN_IF_ERROR(difference_jacobian());
  for (int it = 0; it < 40 && !converged(*ss, 1e-10); ++it) {
    Eigen::VectorXd step = jac.partialPivLu().solve(-g);
    if (!step.allFinite()) break;
    const double shrink = (step.cwiseAbs().cwiseQuotient(0.05 * span)).maxCoeff();
    if (shrink > 1.0) step /= shrink;
    Eigen::VectorXd trial = *u;
    for (int i = 0; i < n; ++i) {
      trial[trims[i].input] = std::clamp(trial[trims[i].input] + step[i], c.u_min[trims[i].input],
                                         c.u_max[trims[i].input]);
    }
    Eigen::VectorXd du(n);
    for (int i = 0; i < n; ++i) du[i] = trial[trims[i].input] - (*u)[trims[i].input];
    if (du.squaredNorm() == 0.0) break;
    FMPC_ASSIGN_OR_RETURN(SteadyStateSummary s1, Solve(model, trial, d, ss->x));
    const Eigen::VectorXd g1 = residual(s1);
    const bool poor = g1.norm() > 0.5 * g.norm();
    jac += (g1 - g - jac * du) * du.transpose() / du.squaredNorm();
    *u = trial;
    *ss = s1;
    g = g1;
    // Broyden drifts on strongly nonlinear plants: refresh the Jacobian when progress stalls.
    if (poor) FMPC_RETURN_IF_ERROR(difference_jacobian());
  }
  if (!converged(*ss, 1e-8)) {
    std::string reached;
    for (const Trim& t : trims) {
      absl::StrAppend(&reached, reached.empty() ? "" : ", ", model.outputs()[t.output].name, " = ",
                      ss->y[t.output], " (target ", t.target, ")");
    }
    return absl::FailedPreconditionError(
        absl::StrCat("trim: the inputs could not reach the targets within bounds: ", reached));
  }
  return absl::OkStatus();
}

absl::StatusOr<OperatingPoint> PointAt(const Scenario& s, const PlantModel& model,
                                       const Eigen::VectorXd& d) {
  OperatingPoint op;
  op.u = s.initial_input.size() ? s.initial_input : model.nominal_input();
  op.d = d;
  FMPC_ASSIGN_OR_RETURN(SteadyStateSummary ss, Solve(model, op.u, op.d, Eigen::VectorXd()));
  if (!s.trims.empty()) FMPC_RETURN_IF_ERROR(ApplyTrims(s.trims, model, op.d, &op.u, &ss));
  op.x = ss.x;
  op.y = ss.y;
  op.setpoint = s.initial_setpoint.size() ? s.initial_setpoint : op.y;
  return op;
}

// Shifts column vector `v` into the right end of `m` (oldest column dropped).
void PushColumn(Eigen::MatrixXd* m, const Eigen::VectorXd& v) {
  if (m->cols() == 0) return;
  if (m->cols() > 1) {
    const Eigen::MatrixXd tail = m->rightCols(m->cols() - 1);
    m->leftCols(m->cols() - 1) = tail;
  }
  m->col(m->cols() - 1) = v;
}

void Allocate(Trajectory* tr, int n, const PlantModel& model) {
  tr->t.resize(n + 1);
  tr->y_true.resize(model.ny(), n + 1);
  tr->y_measured.resize(model.ny(), n + 1);
  tr->setpoint.resize(model.ny(), n + 1);
  tr->u.resize(model.nu(), n + 1);
  tr->d.resize(model.nd(), n + 1);
}

absl::StatusOr<std::unique_ptr<Plant>> MakePlant(const Scenario& s, const OperatingPoint& op) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(s.plant));
  PlantOptions po;
  po.noise_percent = s.noise_percent;
  po.seed = s.seed;
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<Plant> plant, Plant::Create(std::move(model), po));
  FMPC_RETURN_IF_ERROR(plant->SetState(op.x, 0.0));
  return plant;
}

// One run of the sample loop of the header comment, steps 1–4 per sample. The state threaded
// from one sample to the next (history, last input, clamping counts, timers) lives here.
class SampleLoop {
 public:
  // `plant` starts at `start`; the scenario has been validated against its model.
  SampleLoop(const Scenario& scenario, Controller& controller, const OperatingPoint& start,
             Plant& plant)
      : scenario_(scenario),
        controller_(controller),
        start_(start),
        plant_(plant),
        model_(plant.model()),
        samples_(scenario.samples()),
        constraints_(model_.input_constraints()),
        clamped_(model_.nu(), 0),
        u_(start.u) {}

  // Resets the controller and pads the history with the initial steady state.
  absl::Status Start();
  // Sample k: steps 1–4, or only 1–2 at the last sample (k = samples()).
  absl::Status Sample(int k);
  // The result with the metrics of the controlled outputs and the manipulated inputs.
  ClosedLoopResult Finish() &&;

 private:
  // Steps 1–2: records sample k in the trajectory; returns the measured y_k.
  Eigen::VectorXd Measure(int k, double t, const Eigen::VectorXd& d, const Eigen::VectorXd& r);
  // Step 3: the controller's move at sample k, clamped, with inputs not manipulated held.
  absl::StatusOr<Eigen::VectorXd> Move(int k, double t, const Eigen::VectorXd& y,
                                       const Eigen::VectorXd& r);
  // The move the controller wants, within bounds and rate limit; counts the clamped inputs.
  Eigen::VectorXd Clamp(const Eigen::VectorXd& move);

  const Scenario& scenario_;
  Controller& controller_;
  const OperatingPoint& start_;
  Plant& plant_;
  const PlantModel& model_;
  const int samples_;
  const InputConstraints constraints_;
  ClosedLoopResult result_;
  ControllerInput in_;
  std::vector<int> clamped_;
  Eigen::VectorXd u_;
};

absl::Status SampleLoop::Start() {
  ControllerContext ctx;
  ctx.model = &model_;
  ctx.sample_period = scenario_.sample_period;
  ctx.controlled_outputs = scenario_.controlled_outputs;
  ctx.manipulated_inputs = scenario_.manipulated_inputs;
  ctx.constraints = constraints_;
  ctx.initial_input = start_.u;
  ctx.initial_output = start_.y;
  ctx.initial_setpoint = start_.setpoint;
  FMPC_RETURN_IF_ERROR(controller_.Reset(ctx));

  result_.scenario = scenario_.name;
  result_.controller = controller_.name();
  result_.tuning = controller_.tuning_description();
  Allocate(&result_.trajectory, samples_, model_);

  in_.sample_period = scenario_.sample_period;
  in_.last_u = start_.u;
  const int hn = std::max(controller_.output_order(), 0);
  const int hm = std::max(controller_.input_order(), 0);
  in_.history.y = start_.y.replicate(1, hn + 1);
  in_.history.u = start_.u.replicate(1, hm);
  return absl::OkStatus();
}

absl::Status SampleLoop::Sample(int k) {
  const double ts = scenario_.sample_period;
  const double t = k * ts;
  const Eigen::VectorXd d = ValueAt(scenario_.disturbance_steps, start_.d, t);
  const Eigen::VectorXd r = ValueAt(scenario_.setpoint_steps, start_.setpoint, t);
  const Eigen::VectorXd y = Measure(k, t, d, r);
  Trajectory& tr = result_.trajectory;
  if (k == samples_) {
    tr.u.col(k) = u_;
    return absl::OkStatus();
  }
  FMPC_ASSIGN_OR_RETURN(u_, Move(k, t, y, r));
  tr.u.col(k) = u_;
  const auto t0 = Clock::now();
  FMPC_RETURN_IF_ERROR(plant_.Step(u_, d, ts));
  result_.plant_seconds += Seconds(t0);
  PushColumn(&in_.history.u, u_);
  in_.last_u = u_;
  return absl::OkStatus();
}

Eigen::VectorXd SampleLoop::Measure(int k, double t, const Eigen::VectorXd& d,
                                    const Eigen::VectorXd& r) {
  const auto t0 = Clock::now();
  Trajectory& tr = result_.trajectory;
  Eigen::VectorXd y = plant_.Measure();
  tr.t[k] = t;
  tr.y_true.col(k) = plant_.TrueOutputs();
  tr.y_measured.col(k) = y;
  tr.setpoint.col(k) = r;
  tr.d.col(k) = d;
  result_.plant_seconds += Seconds(t0);
  return y;
}

absl::StatusOr<Eigen::VectorXd> SampleLoop::Move(int k, double t, const Eigen::VectorXd& y,
                                                 const Eigen::VectorXd& r) {
  const double ts = scenario_.sample_period;
  in_.k = k;
  in_.time = t;
  in_.y = y;
  in_.setpoint = r;
  const int p = std::max(controller_.setpoint_preview(), 0);
  in_.setpoint_preview.resize(model_.ny(), p);
  for (int j = 0; j < p; ++j) {
    in_.setpoint_preview.col(j) =
        ValueAt(scenario_.setpoint_steps, start_.setpoint, t + (j + 1) * ts);
  }
  PushColumn(&in_.history.y, y);
  const auto t0 = Clock::now();
  absl::StatusOr<Eigen::VectorXd> move = controller_.Move(in_);
  result_.controller_seconds += Seconds(t0);
  if (!move.ok()) return move.status();
  if (move->size() != model_.nu() || !move->allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "controller ", controller_.name(), " at sample ", k, ": expected ", model_.nu(),
        " finite inputs, got ", move->size(), move->allFinite() ? "" : " (non-finite)"));
  }
  return Clamp(*move);
}

Eigen::VectorXd SampleLoop::Clamp(const Eigen::VectorXd& move) {
  Eigen::VectorXd wanted = in_.last_u;
  for (int i : scenario_.manipulated_inputs) wanted[i] = move[i];
  Eigen::VectorXd u = constraints_.Apply(wanted, in_.last_u);
  for (int i = 0; i < model_.nu(); ++i) {
    if (std::abs(u[i] - wanted[i]) > 1e-12 * (1.0 + std::abs(wanted[i]))) ++clamped_[i];
  }
  return u;
}

ClosedLoopResult SampleLoop::Finish() && {
  const Trajectory& tr = result_.trajectory;
  const double event = LastEventTime(scenario_);
  for (int o : scenario_.controlled_outputs) {
    result_.outputs.push_back(ComputeOutputMetrics(tr, o, model_.outputs()[o].span(), event));
    result_.outputs.back().name = model_.outputs()[o].name;
  }
  for (int i : scenario_.manipulated_inputs) {
    result_.inputs.push_back(ComputeInputMetrics(tr, i));
    result_.inputs.back().name = model_.inputs()[i].name;
    result_.inputs.back().clamped_samples = clamped_[i];
  }
  return std::move(result_);
}

}  // namespace

absl::StatusOr<OperatingPoint> InitialOperatingPoint(const Scenario& scenario,
                                                     const PlantModel& model) {
  FMPC_RETURN_IF_ERROR(scenario.Validate(model));
  return PointAt(scenario, model,
                 scenario.initial_disturbance.size() ? scenario.initial_disturbance
                                                     : model.nominal_disturbance());
}

absl::StatusOr<ClosedLoopResult> RunClosedLoop(const Scenario& scenario, Controller& controller) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(scenario.plant));
  FMPC_ASSIGN_OR_RETURN(OperatingPoint op, InitialOperatingPoint(scenario, *model));
  return RunClosedLoop(scenario, controller, op);
}

absl::StatusOr<ClosedLoopResult> RunClosedLoop(const Scenario& scenario, Controller& controller,
                                               const OperatingPoint& start) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<Plant> plant, MakePlant(scenario, start));
  FMPC_RETURN_IF_ERROR(scenario.Validate(plant->model()));
  SampleLoop loop(scenario, controller, start, *plant);
  FMPC_RETURN_IF_ERROR(loop.Start());
  for (int k = 0; k <= scenario.samples(); ++k) FMPC_RETURN_IF_ERROR(loop.Sample(k));
  return std::move(loop).Finish();
}

absl::StatusOr<std::vector<Trajectory>> RunIdentification(const Scenario& scenario) {
  if (!scenario.excitation.has_value()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "scenario ", scenario.name, ": has no excitation (not an identification run)"));
  }
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(scenario.plant));
  FMPC_RETURN_IF_ERROR(scenario.Validate(*model));
  const Excitation& e = *scenario.excitation;
  const double ts = scenario.sample_period;
  const int n = static_cast<int>(std::lround(e.segment_duration / ts));
  const InputConstraints c = model->input_constraints();
  std::vector<Trajectory> out;
  for (size_t seg = 0; seg < e.disturbance_values.size(); ++seg) {
    Eigen::VectorXd d0 = scenario.initial_disturbance.size() ? scenario.initial_disturbance
                                                             : model->nominal_disturbance();
    d0[e.disturbance_index] = e.disturbance_values[seg];
    FMPC_ASSIGN_OR_RETURN(OperatingPoint op, PointAt(scenario, *model, d0));
    FMPC_ASSIGN_OR_RETURN(std::unique_ptr<Plant> plant, MakePlant(scenario, op));
    PrbsOptions po;
    const int nm = static_cast<int>(scenario.manipulated_inputs.size());
    po.center.resize(nm);
    po.constraints.u_min.resize(nm);
    po.constraints.u_max.resize(nm);
    po.constraints.du_max.resize(nm);
    for (int j = 0; j < nm; ++j) {
      const int i = scenario.manipulated_inputs[j];
      po.center[j] = op.u[i];
      po.constraints.u_min[j] = c.u_min[i];
      po.constraints.u_max[j] = c.u_max[i];
      po.constraints.du_max[j] = c.du_max[i];
    }
    po.amplitude = e.amplitude;
    po.min_amplitude_fraction = e.min_amplitude_fraction;
    po.min_hold = e.min_hold;
    po.max_hold = e.max_hold;
    po.seed = e.seed + seg;
    FMPC_ASSIGN_OR_RETURN(AmplitudeModulatedPrbs prbs, AmplitudeModulatedPrbs::Create(po));
    Trajectory tr;
    Allocate(&tr, n, *model);
    Eigen::VectorXd u = op.u;
    for (int k = 0; k <= n; ++k) {
      const Eigen::VectorXd v = prbs.Next();
      for (int j = 0; j < nm; ++j) u[scenario.manipulated_inputs[j]] = v[j];
      tr.t[k] = k * ts;
      tr.y_true.col(k) = plant->TrueOutputs();
      tr.y_measured.col(k) = plant->Measure();
      tr.setpoint.col(k) = op.setpoint;
      tr.u.col(k) = u;
      tr.d.col(k) = d0;
      if (k < n) FMPC_RETURN_IF_ERROR(plant->Step(u, d0, ts));
    }
    out.push_back(std::move(tr));
  }
  return out;
}

OutputMetrics ComputeOutputMetrics(const Trajectory& tr, int output, double span,
                                   double event_time) {
  OutputMetrics m;
  const int n = static_cast<int>(tr.t.size()) - 1;
  if (n < 1) return m;
  const double band = 0.02 * span;
  double last_outside = -1.0;
  bool outside_at_end = false;
  for (int k = 1; k <= n; ++k) {
    const double ts = tr.t[k] - tr.t[k - 1];
    const double e = std::abs(tr.y_true(output, k) - tr.setpoint(output, k));
    m.iae += e * ts;
    m.ise += e * e * ts;
    m.itae += tr.t[k] * e * ts;
    m.max_deviation = std::max(m.max_deviation, e);
    if (tr.t[k] >= event_time && e > band) {
      last_outside = tr.t[k];
      outside_at_end = k == n;
    }
  }
  if (outside_at_end) {
    m.settling_time = -1.0;
  } else {
    // The first sample after the last excursion is where the output is back in the band.
    m.settling_time = last_outside < 0.0 ? 0.0 : last_outside - event_time + (tr.t[1] - tr.t[0]);
  }
  return m;
}

InputMetrics ComputeInputMetrics(const Trajectory& tr, int input) {
  InputMetrics m;
  for (int k = 1; k < tr.u.cols(); ++k) m.travel += std::abs(tr.u(input, k) - tr.u(input, k - 1));
  return m;
}

}  // namespace fmpc
