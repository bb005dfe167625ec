#include "experiments/physical_baseline.h"

#include <time.h>

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "nlohmann/json.hpp"
#include "plants/closed_loop.h"
#include "plants/nmpc_controller.h"
#include "plants/physical_model_predictor.h"
#include "plants/plant_registry.h"

namespace fmpc {
namespace {

double ProcessCpuSeconds() {
  timespec t{};
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

// Forwards to an NMPC controller and prints a progress line every 50 moves.
class ProgressController final : public Controller {
 public:
  ProgressController(const ExperimentContext* ctx, NmpcController* inner,
                     const PhysicalModelPredictor* predictor)
      : ctx_(ctx), inner_(inner), predictor_(predictor) {}
  std::string name() const override { return inner_->name(); }
  std::string tuning_description() const override { return inner_->tuning_description(); }
  int output_order() const override { return inner_->output_order(); }
  int input_order() const override { return inner_->input_order(); }
  int setpoint_preview() const override { return inner_->setpoint_preview(); }
  absl::Status Reset(const ControllerContext& context) override { return inner_->Reset(context); }
  absl::StatusOr<Eigen::VectorXd> Move(const ControllerInput& input) override {
    absl::StatusOr<Eigen::VectorXd> u = inner_->Move(input);
    const int moves = inner_->stats().moves;
    if (moves % 50 == 0) {
      const PhysicalModelCounters c = predictor_->counters();
      Progress(*ctx_,
               absl::StrFormat("    physical-model NMPC: %d moves, %.2f Jacobian "
                               "predictions/move, %.2f Ipopt iterations/move",
                               moves, static_cast<double>(c.jacobian_predictions) / moves,
                               static_cast<double>(inner_->stats().solver_iterations) / moves));
    }
    return u;
  }

 private:
  const ExperimentContext* ctx_;
  NmpcController* inner_;
  const PhysicalModelPredictor* predictor_;
};

// The case's disturbance and the integration settings of the column's ODEs.
PhysicalModelPredictorOptions PredictorOptions(const Scenario& scenario, const OperatingPoint& op,
                                               PhysicalModelCase which) {
  PhysicalModelPredictorOptions po;
  po.sample_period = scenario.sample_period;
  po.disturbance = op.d;
  if (which == PhysicalModelCase::kTrue) {
    po.initial_disturbance = op.d;  // the plant starts at the design case's steady state
    for (const ScheduledStep& step : scenario.disturbance_steps)
      po.disturbance[step.index] = step.value;
  }
  // Tolerances (docs/RESULTS.md, Fig. 13): rtol 1e-6 with atol 1e-10 per unit of state span;
  // the sensitivities under CVODES' error test (accurate to ~1e-5 relative against a 1e-10
  // reference) by forward difference quotients (half the right-hand sides of centered ones,
  // same accuracy at this rtol).
  po.rtol = 1e-6;
  po.atol_fraction = 1e-10;
  po.sensitivity_error_control = true;
  po.sensitivity_forward_differences = true;
  // The Jacobian along the NMPC's own plan directions (Nc = 3 moves, then held): 27 instead of
  // 55 sensitivity vector-segments per Jacobian prediction on the SISO column.
  po.held_after = 3;
  return po;
}

// `per_unit` per scaled unit² of each tag: the diagonal weight per engineering unit².
Eigen::VectorXd PerScaledUnitWeights(const std::vector<Tag>& tags, double per_unit) {
  Eigen::VectorXd w(static_cast<Eigen::Index>(tags.size()));
  for (size_t j = 0; j < tags.size(); ++j) {
    const double span = tags[j].span();
    w[static_cast<Eigen::Index>(j)] = per_unit / (span * span);
  }
  return w;
}

NmpcControllerOptions ControllerOptions(const PlantModel& model,
                                        PhysicalModelPredictor* predictor) {
  NmpcControllerOptions co;
  co.name = "nmpc-physical";
  co.predictor_description = predictor->Describe();
  // The rule models' NMPC settings (MakeSpec): N0 = 10, Nc = 3, Q = 1 per scaled unit², R =
  // 1e-6 per scaled unit², the solver capped at 2 s per move.
  co.nmpc.horizon = 10;
  co.nmpc.control_horizon = 3;
  co.nmpc.output_weight = PerScaledUnitWeights(model.outputs(), 1.0);
  co.nmpc.move_weight = PerScaledUnitWeights(model.inputs(), 1e-6);
  co.nmpc.disturbance = DisturbanceModel::kBias;
  // Ipopt's iteration cap decides, not the wall clock (the machine is shared): the budget is a
  // safety net far above the longest move (docs/RESULTS.md, Fig. 13), so the run does not
  // depend on the machine's load.
  co.nmpc.max_iterations = 30;
  co.nmpc.time_budget_s = 600.0;
  co.on_reset = [predictor] { predictor->ResetState(); };
  return co;
}

// The run's cost: the members appended to its JSON object.
nlohmann::ordered_json CostJson(const NmpcControllerStats& st, const PhysicalModelCounters& pc,
                                double cpu, double wall) {
  const double moves = std::max(1, st.moves);
  const double steps_per_jacobian =
      pc.jacobian_predictions > 0
          ? static_cast<double>(pc.jacobian_steps) / static_cast<double>(pc.jacobian_predictions)
          : 0.0;
  return {{"moves", st.moves},
          {"fallbacks", st.moves - st.rung_count[0]},
          {"rungs", nlohmann::ordered_json::array(
                        {st.rung_count[0], st.rung_count[1], st.rung_count[2], st.rung_count[3]})},
          {"solver_iterations_per_move", st.solver_iterations / moves},
          {"jacobian_predictions_per_move", static_cast<double>(pc.jacobian_predictions) / moves},
          {"plain_predictions_per_move", static_cast<double>(pc.predictions) / moves},
          {"cvode_steps_per_jacobian_prediction", steps_per_jacobian},
          {"process_cpu_s", cpu},
          {"wall_s", wall},
          {"max_move_wall_s", st.max_wall_time_s}};
}

std::string SummaryLine(const ControllerRun& run, const Scenario& scenario,
                        const NmpcControllerStats& st, const PhysicalModelCounters& pc,
                        double cpu) {
  const double moves = std::max(1, st.moves);
  const OutputMetrics& y = run.result.outputs[0];
  return absl::StrFormat(
      "  %-22s %s: IAE %.5g, max dev %.4g, settling %.0f, fallbacks "
      "%d, %.2f Jacobian predictions/move, %.1f s CPU (%.3f s/move)",
      run.label, scenario.name, y.iae, y.max_deviation, y.settling_time,
      st.moves - st.rung_count[0], static_cast<double>(pc.jacobian_predictions) / moves, cpu,
      cpu / moves);
}

}  // namespace

absl::StatusOr<ControllerRun> PhysicalModelRun(const ExperimentContext& ctx,
                                               const Scenario& scenario, PhysicalModelCase which) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> plant_model, MakePlantModel(scenario.plant));
  FMPC_ASSIGN_OR_RETURN(OperatingPoint op, InitialOperatingPoint(scenario, *plant_model));
  // The loop's channels only (x_D <- L for the SISO column): the inputs the scenario does not
  // manipulate are held at their operating values, exactly as the runner holds them, so the
  // sensitivities are w.r.t. the manipulated inputs only (physical_model_predictor.h).
  FMPC_ASSIGN_OR_RETURN(
      std::unique_ptr<ChannelSubsetModel> model,
      ChannelSubsetModel::Create(plant_model->Clone(), scenario.manipulated_inputs,
                                 scenario.controlled_outputs, op.u));
  FMPC_ASSIGN_OR_RETURN(
      std::unique_ptr<PhysicalModelPredictor> p,
      PhysicalModelPredictor::Create(model->Clone(), PredictorOptions(scenario, op, which)));
  PhysicalModelPredictor* raw = p.get();
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<NmpcController> c,
                        NmpcController::Create(raw, ControllerOptions(*model, raw)));
  Scenario run = scenario;
  if (ctx.quick) run.duration = std::min(run.duration, 5.0 * run.sample_period);
  ControllerRun out;
  out.label =
      which == PhysicalModelCase::kTrue ? "physical-model NMPC, true model" : "physical-model NMPC";
  const double cpu0 = ProcessCpuSeconds();
  const auto wall0 = std::chrono::steady_clock::now();
  ProgressController progress(&ctx, c.get(), raw);
  FMPC_ASSIGN_OR_RETURN(out.result, RunClosedLoop(run, progress));
  const double cpu = ProcessCpuSeconds() - cpu0;
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  out.tuning = c->tuning_description();
  const NmpcControllerStats& st = c->stats();
  const PhysicalModelCounters pc = raw->counters();
  out.extra_json = CostJson(st, pc, cpu, wall);
  Progress(ctx, SummaryLine(out, scenario, st, pc, cpu));
  return out;
}

}  // namespace fmpc
