#include "plants/dcs/dcs_session.h"

#include <algorithm>
#include <memory>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "plants/pid_controller.h"
#include "plants/plant_registry.h"
#include "plants/scenario.h"

namespace fmpc {
namespace {

// Steady-state samples streamed before t_0: enough for any window (orders are at most 20).
constexpr int kPreroll = 21;

absl::StatusOr<Scenario> ScenarioFor(const std::string& plant, const std::string& name) {
  FMPC_ASSIGN_OR_RETURN(Scenario s, FindScenario(name));
  if (s.plant != plant) {
    return absl::InvalidArgumentError(
        absl::StrCat("--scenario: ", name, " is for plant ", s.plant, ", not ", plant));
  }
  return s;
}

absl::Status CheckSize(const std::vector<double>& v, size_t expected, const char* flag) {
  if (!v.empty() && v.size() != expected) {
    return absl::InvalidArgumentError(absl::StrCat(
        flag, ": expected ", expected, " value(s), one per manipulated input, got ", v.size()));
  }
  return absl::OkStatus();
}

Eigen::VectorXd ToVector(const std::vector<double>& v) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
  for (size_t i = 0; i < v.size(); ++i) out[static_cast<Eigen::Index>(i)] = v[i];
  return out;
}

}  // namespace

absl::StatusOr<IdentifySummary> IdentifyToHistorian(const Connection& historian,
                                                    const IdentifyOptions& options) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(options.plant));
  const std::string name = options.scenario.empty() ? "ident_" + options.plant : options.scenario;
  FMPC_ASSIGN_OR_RETURN(Scenario s, ScenarioFor(options.plant, name));
  if (!s.excitation.has_value()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--scenario: ", name, " is not an identification run (no excitation)"));
  }
  const size_t nm = s.manipulated_inputs.size();
  FMPC_RETURN_IF_ERROR(CheckSize(options.center, nm, "--center"));
  FMPC_RETURN_IF_ERROR(CheckSize(options.amplitude, nm, "--amplitude"));
  if (!options.center.empty()) {
    Eigen::VectorXd u0 = s.initial_input.size() ? s.initial_input : model->nominal_input();
    for (size_t i = 0; i < nm; ++i) u0[s.manipulated_inputs[i]] = options.center[i];
    s.initial_input = u0;
    s.trims.clear();  // the centre given replaces the scenario's trimmed operating point
  }
  if (!options.amplitude.empty()) s.excitation->amplitude = ToVector(options.amplitude);
  if (!options.disturbance_values.empty()) {
    s.excitation->disturbance_values = options.disturbance_values;
  }
  if (options.samples < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("--samples: must be > 0, got ", options.samples));
  }
  if (options.samples > 0) s.excitation->segment_duration = options.samples * s.sample_period;
  if (options.seed != 0) s.excitation->seed = options.seed;
  if (options.gap_samples <= 3) {
    return absl::InvalidArgumentError(absl::StrCat(
        "gap_samples: must be > 3 (the server's default hold), got ", options.gap_samples));
  }
  FMPC_ASSIGN_OR_RETURN(const int64_t ts_us, SamplePeriodUs(*model, s.sample_period));
  FMPC_ASSIGN_OR_RETURN(std::vector<Trajectory> segments, RunIdentification(s));

  IdentifySummary out;
  out.scenario = name;
  out.segments = static_cast<int>(segments.size());
  const int64_t end = FloorToGrid(options.end_us != 0 ? options.end_us : NowUs(), ts_us);
  // Lay the segments out backwards from `end`, the last one ending there.
  std::vector<int64_t> starts(segments.size());
  int64_t seg_end = end;
  for (size_t j = segments.size(); j-- > 0;) {
    const int64_t rows = segments[j].t.size();
    starts[j] = seg_end - (rows - 1) * ts_us;
    seg_end = starts[j] - options.gap_samples * ts_us;
  }
  HistorianStream stream(&historian, *model);
  for (size_t j = 0; j < segments.size(); ++j) {
    const Trajectory& tr = segments[j];
    for (Eigen::Index k = 0; k < tr.t.size(); ++k) {
      const int64_t t_us = starts[j] + k * ts_us;
      stream.AddOutputs(t_us, tr.y_measured.col(k));
      stream.AddInputs(t_us, tr.u.col(k));
    }
  }
  FMPC_RETURN_IF_ERROR(stream.Flush());
  out.samples_sent = stream.samples_sent();
  out.from_us = starts.empty() ? end : starts.front();
  out.to_us = end;
  out.trajectories = std::move(segments);
  return out;
}

absl::StatusOr<DcsRunSummary> RunThroughServer(const Connection& historian,
                                               const Connection& control,
                                               const DcsRunOptions& options) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(options.plant));
  FMPC_ASSIGN_OR_RETURN(Scenario scenario, ScenarioFor(options.plant, options.scenario));
  if (scenario.excitation.has_value()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--scenario: ", options.scenario, " is an identification run; use `fmpc-plant identify`"));
  }
  if (options.controller != "nmpc" && options.controller != "pid" && options.controller != "pi") {
    return absl::InvalidArgumentError(
        absl::StrCat("--controller: expected nmpc, pid or pi, got \"", options.controller, "\""));
  }
  if (options.controller != "nmpc" && options.tune != "simc" && options.tune != "iae") {
    return absl::InvalidArgumentError(
        absl::StrCat("--tune: expected simc or iae, got \"", options.tune, "\""));
  }
  if (options.controller == "nmpc" && options.model.empty()) {
    return absl::InvalidArgumentError("--model: required with --controller nmpc");
  }
  if (options.gap_samples <= 3) {
    return absl::InvalidArgumentError(absl::StrCat(
        "gap_samples: must be > 3 (the server's default hold), got ", options.gap_samples));
  }
  return RunScenarioThroughServer(historian, control, *model, scenario, options);
}

absl::StatusOr<DcsRunSummary> RunScenarioThroughServer(
    const Connection& historian, const Connection& control, const PlantModel& model,
    const Scenario& scenario, const DcsRunOptions& options, PidDesignOptions pid) {
  FMPC_ASSIGN_OR_RETURN(const int64_t ts_us, SamplePeriodUs(model, scenario.sample_period));

  HistorianStream stream(&historian, model);
  int64_t start = options.start_us;
  if (start == 0) {
    FMPC_ASSIGN_OR_RETURN(const int64_t stored_or_now, StoredOrNowGridUs(historian, model, ts_us));
    start = stored_or_now + (options.gap_samples + kPreroll) * ts_us;
  } else {
    FMPC_RETURN_IF_ERROR(CheckStartOnGrid(start, ts_us));
  }
  RunRecorder recorder(&stream, start, ts_us, kPreroll);

  DcsRunSummary out;
  out.start_us = start;
  std::unique_ptr<RemoteNmpcController> nmpc;
  std::unique_ptr<MultiLoopPid> loops;
  std::unique_ptr<StreamingController> streaming;
  Controller* controller = nullptr;
  if (options.controller == "nmpc") {
    RemoteNmpcOptions ro;
    ro.model = options.model;
    ro.control = &control;
    ro.recorder = &recorder;
    ro.deadline = options.deadline;
    FMPC_ASSIGN_OR_RETURN(nmpc, RemoteNmpcController::Create(std::move(ro)));
    controller = nmpc.get();
  } else {
    pid.type = options.controller == "pi" ? PidType::kPi : PidType::kPid;
    pid.tune_by_iae = options.tune == "iae";
    FMPC_ASSIGN_OR_RETURN(PidDesign design, DesignPid(scenario, pid));
    out.design = design.ToString(model);
    loops = std::make_unique<MultiLoopPid>(options.controller, design.loops);
    streaming = std::make_unique<StreamingController>(loops.get(), &recorder);
    controller = streaming.get();
  }
  FMPC_ASSIGN_OR_RETURN(out.result, RunClosedLoop(scenario, *controller));
  FMPC_RETURN_IF_ERROR(recorder.Finish(out.result.trajectory));
  out.samples_sent = stream.samples_sent();
  out.ingest_calls = stream.ingest_calls();
  if (nmpc != nullptr) {
    out.nmpc = nmpc->stats();
    out.nmpc_tuning = nmpc->tuning_description();
  }
  return out;
}

std::string SummaryLine(const DcsRunSummary& s) {
  const ClosedLoopResult& r = s.result;
  std::string line = absl::StrCat(r.scenario, " ", r.controller);
  if (!r.outputs.empty()) {
    const OutputMetrics& y = r.outputs.front();
    absl::StrAppend(&line, absl::StrFormat(" output=%s iae=%.4f ise=%.4e max_dev=%.4g "
                                           "settling_s=%.0f",
                                           y.name, y.iae, y.ise, y.max_deviation, y.settling_time));
  }
  if (!r.inputs.empty()) {
    const InputMetrics& u = r.inputs.front();
    absl::StrAppend(&line, absl::StrFormat(" input=%s travel=%.4g clamped=%d", u.name, u.travel,
                                           u.clamped_samples));
  }
  absl::StrAppend(&line, " samples_sent=", s.samples_sent, " ingest_calls=", s.ingest_calls);
  if (s.nmpc.has_value()) {
    absl::StrAppend(&line,
                    absl::StrFormat(" moves=%d fallbacks=%d screened=%d rule_set=%d "
                                    "optimize_p50_ms=%.2f optimize_max_ms=%.2f",
                                    s.nmpc->moves, s.nmpc->fallbacks(), s.nmpc->screened,
                                    s.nmpc->rule_set_version, s.nmpc->RoundTripQuantileMs(0.5),
                                    s.nmpc->RoundTripQuantileMs(1.0)));
  }
  return line;
}

}  // namespace fmpc
