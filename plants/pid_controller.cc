#include "plants/pid_controller.h"

#include <cmath>
#include <memory>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/base/status_macros.h"
#include "plants/plant_registry.h"

namespace fmpc {

MultiLoopPid::MultiLoopPid(std::string name, std::vector<PidLoop> loops)
    : name_(std::move(name)), loops_(std::move(loops)) {}

std::string MultiLoopPid::tuning_description() const {
  std::vector<std::string> parts;
  for (size_t i = 0; i < loops_.size(); ++i) {
    const std::string label = i < labels_.size()
                                  ? labels_[i]
                                  : absl::StrCat("y", loops_[i].output, "<-u", loops_[i].input);
    parts.push_back(absl::StrCat(label, ": ", loops_[i].tuning.ToString()));
  }
  return absl::StrJoin(parts, "; ");
}

absl::Status MultiLoopPid::Reset(const ControllerContext& ctx) {
  pids_.clear();
  labels_.clear();
  for (size_t i = 0; i < loops_.size(); ++i) {
    const PidLoop& l = loops_[i];
    if (l.output < 0 || l.output >= ctx.model->ny() || l.input < 0 || l.input >= ctx.model->nu()) {
      return absl::InvalidArgumentError(absl::StrCat("loops[", i, "]: output ", l.output,
                                                     " or input ", l.input, " out of range"));
    }
    PidOptions o;
    o.tuning = l.tuning;
    o.ts = ctx.sample_period;
    o.u_min = ctx.constraints.u_min[l.input];
    o.u_max = ctx.constraints.u_max[l.input];
    o.du_max = ctx.constraints.du_max[l.input];
    FMPC_ASSIGN_OR_RETURN(PidController pid, PidController::Create(o));
    pid.Reset(ctx.initial_input[l.input], ctx.initial_output[l.output],
              ctx.initial_setpoint[l.output]);
    pids_.push_back(pid);
    labels_.push_back(
        absl::StrCat(ctx.model->outputs()[l.output].name, "<-", ctx.model->inputs()[l.input].name));
  }
  return absl::OkStatus();
}

absl::StatusOr<Eigen::VectorXd> MultiLoopPid::Move(const ControllerInput& in) {
  Eigen::VectorXd u = in.last_u;
  for (size_t i = 0; i < loops_.size(); ++i) {
    PidController& pid = pids_[i];
    // The runner may have clamped further: integrate from what was applied (anti-windup).
    pid.TrackAppliedInput(in.last_u[loops_[i].input]);
    FMPC_ASSIGN_OR_RETURN(double ui,
                          pid.Update(in.setpoint[loops_[i].output], in.y[loops_[i].output]));
    u[loops_[i].input] = ui;
  }
  return u;
}

namespace {

// One open-loop step of `du` on input `input`, returning the FOPDT of output `output`.
absl::StatusOr<Fopdt> StepTest(const Scenario& scenario, const OperatingPoint& op, int output,
                               int input, double du, double duration) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(scenario.plant));
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<Plant> plant, Plant::Create(std::move(model)));
  FMPC_RETURN_IF_ERROR(plant->SetState(op.x));
  const double ts = scenario.sample_period;
  const int n = static_cast<int>(std::lround(duration / ts));
  Eigen::VectorXd t(n + 1), y(n + 1);
  Eigen::VectorXd u = op.u;
  u[input] += du;
  for (int k = 0; k <= n; ++k) {
    t[k] = k * ts;
    y[k] = plant->TrueOutputs()[output];
    if (k < n) FMPC_RETURN_IF_ERROR(plant->Step(u, op.d, ts));
  }
  FMPC_ASSIGN_OR_RETURN(FopdtFitSummary fit, IdentifyFopdt(t, y, 0.0, op.y[output], du));
  if (fit.termination != FopdtFitSummary::Termination::kConverged) {
    return absl::FailedPreconditionError(
        absl::StrCat("step test of ", plant->model().outputs()[output].name, ": ", fit.message));
  }
  return fit.fopdt;
}

}  // namespace

std::string PidDesign::ToString(const PlantModel& model) const {
  std::vector<std::string> parts;
  for (size_t i = 0; i < loops.size(); ++i) {
    parts.push_back(absl::StrCat(model.outputs()[loops[i].output].name, "<-",
                                 model.inputs()[loops[i].input].name, " [", method, "; FOPDT ",
                                 i < models.size() ? models[i].ToString() : "-",
                                 "]: ", loops[i].tuning.ToString()));
  }
  return absl::StrJoin(parts, "; ");
}

double ScaledIae(const ClosedLoopResult& result, const PlantModel& model) {
  double cost = 0.0;
  for (const OutputMetrics& m : result.outputs) {
    for (const Tag& tag : model.outputs()) {
      if (tag.name == m.name) cost += m.iae / tag.span();
    }
  }
  return cost;
}

absl::StatusOr<PidDesign> DesignPid(const Scenario& scenario, const PidDesignOptions& options) {
  if (!(options.travel_weight >= 0.0) || !std::isfinite(options.travel_weight)) {
    return absl::InvalidArgumentError("travel_weight: must be finite and >= 0");
  }
  if (!(options.tau_c_factor > 0.0)) {
    return absl::InvalidArgumentError("tau_c_factor: must be > 0");
  }
  if (!(options.step_test.step_fraction > 0.0 && options.step_test.step_fraction < 0.5)) {
    return absl::InvalidArgumentError("step_test.step_fraction: must be in (0, 0.5)");
  }
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(scenario.plant));
  FMPC_ASSIGN_OR_RETURN(OperatingPoint op, InitialOperatingPoint(scenario, *model));
  const double duration =
      options.step_test.duration > 0.0 ? options.step_test.duration : scenario.duration;
  PidDesign design;
  design.method = "simc";
  for (size_t i = 0; i < scenario.controlled_outputs.size(); ++i) {
    const int o = scenario.controlled_outputs[i];
    const int in = scenario.manipulated_inputs[i];
    const double du = options.step_test.step_fraction * model->inputs()[in].span();
    FMPC_ASSIGN_OR_RETURN(Fopdt up, StepTest(scenario, op, o, in, du, duration));
    FMPC_ASSIGN_OR_RETURN(Fopdt down, StepTest(scenario, op, o, in, -du, duration));
    Fopdt avg{0.5 * (up.gain + down.gain), 0.5 * (up.tau + down.tau),
              0.5 * (up.theta + down.theta)};
    SimcOptions so;
    so.type = options.type == PidType::kPi ? SimcOptions::Type::kPi : SimcOptions::Type::kPid;
    so.ts = scenario.sample_period;
    so.tau_c = options.tau_c_factor * (avg.theta + 0.5 * so.ts);
    FMPC_ASSIGN_OR_RETURN(PidTuning tuning, SimcTuning(avg, so));
    design.models.push_back(avg);
    design.loops.push_back({o, in, tuning});
  }
  if (!options.tune_by_iae) return design;
  const std::string name = options.type == PidType::kPi ? "pi" : "pid";
  LoopCost cost = [&](const std::vector<PidTuning>& t) -> absl::StatusOr<double> {
    std::vector<PidLoop> loops = design.loops;
    for (size_t i = 0; i < loops.size(); ++i) loops[i].tuning = t[i];
    MultiLoopPid pid(name, loops);
    FMPC_ASSIGN_OR_RETURN(ClosedLoopResult r, RunClosedLoop(scenario, pid, op));
    double travel = 0.0;
    for (size_t i = 0; i < r.inputs.size(); ++i) {
      travel += r.inputs[i].travel / model->inputs()[scenario.manipulated_inputs[i]].span();
    }
    return ScaledIae(r, *model) + options.travel_weight * travel;
  };
  std::vector<PidTuning> initial;
  for (const PidLoop& l : design.loops) initial.push_back(l.tuning);
  FMPC_ASSIGN_OR_RETURN(design.tuner, TuneLoops(initial, cost, options.tuner));
  for (size_t i = 0; i < design.loops.size(); ++i) design.loops[i].tuning = design.tuner.best[i];
  design.method = "simc+iae";
  return design;
}

}  // namespace fmpc
