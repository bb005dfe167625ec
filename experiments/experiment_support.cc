#include "experiments/experiment_support.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "plants/dcs/historian_stream.h"
#include "plants/pid_controller.h"
#include "plants/plant_registry.h"

namespace fmpc {
namespace {

constexpr int kGapSamples = 10;

// `s` as a gnuplot double-quoted string (gnuplot's escapes: `"` and `\` with a backslash, a
// newline as \n); other control characters, which a title cannot show, as spaces.
std::string GnuplotString(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else if (static_cast<unsigned char>(c) < 0x20) {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out + "\"";
}

}  // namespace

void Progress(const ExperimentContext& ctx, const std::string& line) {
  if (ctx.log != nullptr) *ctx.log << line << std::endl;
}

absl::StatusOr<fmpc::v1::ModelSpec> MakeSpec(const Scenario& scenario, const SpecChoice& choice) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(scenario.plant));
  FMPC_ASSIGN_OR_RETURN(const int64_t unit_us, PlantTimeUnitUs(*model));
  fmpc::v1::ModelSpec spec;
  spec.set_name(choice.name);
  spec.set_description(absl::StrCat("experiment model for ", scenario.name));
  spec.set_sample_period_s(scenario.sample_period * static_cast<double>(unit_us) * 1e-6);
  spec.set_output_order(3);
  spec.set_input_order(3);
  spec.set_predictor(choice.predictor);
  spec.set_t_norm(choice.t_norm);
  const InputConstraints c = model->input_constraints();
  const bool cstr = scenario.plant == "cstr";
  for (int o : scenario.controlled_outputs) {
    const Tag& t = model->outputs()[static_cast<size_t>(o)];
    auto* s = spec.add_outputs();
    s->set_tag(t.name);
    s->set_unit(t.unit);
    s->set_range_lo(cstr ? 0.40 : t.lo);
    s->set_range_hi(cstr ? 0.56 : t.hi);
    // Q = 1 per scaled unit² (the paper's Q = I on scaled outputs).
    spec.mutable_nmpc()->add_output_weights(cstr ? 0.0256 : 1.0);
  }
  for (int i : scenario.manipulated_inputs) {
    const Tag& t = model->inputs()[static_cast<size_t>(i)];
    auto* s = spec.add_inputs();
    s->set_tag(t.name);
    s->set_unit(t.unit);
    s->set_range_lo(t.lo);
    s->set_range_hi(t.hi);
    spec.mutable_nmpc()->add_move_weights(cstr ? 2.5e-6 : 1e-6);
    auto* lim = spec.mutable_nmpc()->add_input_limits();
    lim->set_tag(t.name);
    lim->set_u_min(c.u_min[i]);
    lim->set_u_max(c.u_max[i]);
    lim->set_du_max(c.du_max[i]);
  }
  auto* f = spec.mutable_fractal();
  f->set_mode(choice.mode);
  f->set_epsilon(0.05);
  f->set_eta(1e-4);
  // The server refuses an option its predictor would ignore.
  const fmpc::v1::PredictorVariant p = choice.predictor;
  if (p == fmpc::v1::PREDICTOR_VARIANT_CONTEXT ||
      p == fmpc::v1::PREDICTOR_VARIANT_SCHEDULED_LINEAR) {
    f->set_context_band(0.1);
    f->set_context_filter(0.78);
  }
  if (p == fmpc::v1::PREDICTOR_VARIANT_CONTEXT || p == fmpc::v1::PREDICTOR_VARIANT_LOCAL_LINEAR ||
      p == fmpc::v1::PREDICTOR_VARIANT_HYBRID) {
    if (choice.chi == ChiNeighbourhood::kSmooth) {
      f->set_bandwidth(kSmoothChiBandwidth);
    } else {
      f->set_neighbors(16);
    }
  }
  auto* n = spec.mutable_nmpc();
  n->set_prediction_horizon(10);
  n->set_control_horizon(3);
  n->set_max_solve_time_ms(2000.0);
  const bool raw = choice.predictor == fmpc::v1::PREDICTOR_VARIANT_RAW;
  // Raw R1 starts from its own table, not from y_k: eq. 7's bias (docs/CONTROL.md).
  n->set_disturbance_handling(raw ? fmpc::v1::DISTURBANCE_HANDLING_BIAS
                                  : fmpc::v1::DISTURBANCE_HANDLING_NONE);
  n->set_screen_ramps(!raw);
  if (!raw && choice.estimation == Estimation::kObserverAndMoveSuppression) {
    n->set_disturbance_handling(fmpc::v1::DISTURBANCE_HANDLING_OBSERVER);
    for (int i = 0; i < n->move_weights_size(); ++i) {
      // One suppression for every input, against the outputs' common weight.
      n->set_move_weights(i, kNoisyMoveSuppression * n->output_weights(0));
    }
  }
  // A loop measured with noise its identification run did not have (the paper's Figs. 8, 9 and
  // 14): the noise-aware χ fit is told the sensor's noise, √2 × its σ per increment in the
  // model's scaled units, as a user states a transmitter's noise. The data cannot show it: the
  // identification runs are noise-free.
  const bool noise_aware =
      p == fmpc::v1::PREDICTOR_VARIANT_CONTEXT || p == fmpc::v1::PREDICTOR_VARIANT_LOCAL_LINEAR ||
      p == fmpc::v1::PREDICTOR_VARIANT_HYBRID || p == fmpc::v1::PREDICTOR_VARIANT_SCHEDULED_LINEAR;
  if (noise_aware && scenario.noise_percent > 0.0) {
    double worst = 0.0;
    for (int k = 0; k < spec.outputs_size(); ++k) {
      const Tag& t = model->outputs()[static_cast<size_t>(scenario.controlled_outputs[k])];
      const double spec_span = spec.outputs(k).range_hi() - spec.outputs(k).range_lo();
      worst = std::max(worst, scenario.noise_percent / 100.0 * (t.hi - t.lo) / spec_span);
    }
    f->set_increment_noise(std::sqrt(2.0) * worst);
  }
  return spec;
}

absl::StatusOr<IdentifySummary> Identify(const ExperimentContext& ctx, const std::string& plant,
                                         const IdentifyRun& run) {
  IdentifyOptions o;
  o.plant = plant;
  o.center = run.center;
  o.amplitude = run.amplitude;
  o.disturbance_values = run.disturbance_values;
  o.samples = run.samples;
  o.seed = run.seed;
  // IdentifyToHistorian lays the run out in the past ending at end_us; the experiments of one
  // server follow each other on the same tags, so the run is placed after everything already
  // stored (earlier identifications and closed loops, which run ahead of the wall clock).
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(plant));
  FMPC_ASSIGN_OR_RETURN(Scenario ident, FindScenario("ident_" + plant));
  if (ctx.seed_offset != 0) {
    o.seed = (run.seed != 0 ? run.seed : ident.excitation->seed) + ctx.seed_offset;
  }
  FMPC_ASSIGN_OR_RETURN(const int64_t ts_us, SamplePeriodUs(*model, ident.sample_period));
  FMPC_ASSIGN_OR_RETURN(const int64_t stored_or_now,
                        StoredOrNowGridUs(*ctx.connection, *model, ts_us));
  const int64_t per_segment =
      run.samples > 0 ? run.samples
                      : std::llround(ident.excitation->segment_duration / ident.sample_period);
  const int64_t segments = static_cast<int64_t>(run.disturbance_values.empty()
                                                    ? ident.excitation->disturbance_values.size()
                                                    : run.disturbance_values.size());
  o.end_us =
      stored_or_now + (segments * (per_segment + 1 + o.gap_samples) + 2 * kGapSamples) * ts_us;
  FMPC_ASSIGN_OR_RETURN(IdentifySummary s, IdentifyToHistorian(*ctx.connection, o));
  std::string d;
  for (double v : run.disturbance_values) absl::StrAppend(&d, d.empty() ? "" : ",", v);
  Progress(ctx, absl::StrFormat("  identify %s: %d segment(s) at d = {%s}, APRBS seed %d, %d "
                                "historian samples",
                                plant, s.segments, d, o.seed != 0 ? o.seed : ident.excitation->seed,
                                s.samples_sent));
  return s;
}

absl::StatusOr<fmpc::v1::BuildStatistics> BuildModel(const ExperimentContext& ctx,
                                                     const fmpc::v1::ModelSpec& spec,
                                                     int64_t from_us, int64_t to_us,
                                                     fmpc::v1::SimilarityMode mode_override,
                                                     bool create) {
  const Connection& c = *ctx.connection;
  if (create) {
    {
      auto context = c.NewContext();
      fmpc::v1::DeleteModelRequest del;
      del.set_name(spec.name());
      fmpc::v1::DeleteModelResponse ignored;
      (void)c.models().DeleteModel(context.get(), del, &ignored);  // NOT_FOUND is fine
    }
    auto context = c.NewContext();
    fmpc::v1::CreateModelRequest request;
    *request.mutable_spec() = spec;
    // --quick: a shorter solver cap per move (the smoke test checks plumbing, not optimality).
    if (ctx.quick) request.mutable_spec()->mutable_nmpc()->set_max_solve_time_ms(250.0);
    // The paper identifies on the whole run: nothing is held out, so the figures' models are
    // the paper's (the validation of these plants is measured by fmpc_model_validation).
    if (!request.spec().validation().has_holdout_fraction()) {
      request.mutable_spec()->mutable_validation()->set_holdout_fraction(0.0);
    }
    fmpc::v1::Model created;
    const grpc::Status s = c.models().CreateModel(context.get(), request, &created);
    if (!s.ok()) {
      return absl::Status(FromGrpcStatus(s).code(),
                          absl::StrCat("CreateModel ", spec.name(), ": ", s.error_message()));
    }
  }
  auto context = c.NewContext(std::chrono::milliseconds(600000));
  fmpc::v1::RebuildRuleSetRequest request;
  request.set_model(spec.name());
  request.set_from_us(from_us);
  request.set_to_us(to_us);
  request.set_mode_override(mode_override);
  auto reader = c.models().RebuildRuleSet(context.get(), request);
  fmpc::v1::RebuildEvent event;
  std::optional<fmpc::v1::BuildStatistics> done;
  while (reader->Read(&event)) {
    if (event.has_done()) done = event.done();
  }
  const grpc::Status s = reader->Finish();
  if (!s.ok()) {
    return absl::Status(FromGrpcStatus(s).code(),
                        absl::StrCat("RebuildRuleSet ", spec.name(), ": ", s.error_message()));
  }
  if (!done.has_value()) {
    return absl::InternalError(absl::StrCat("RebuildRuleSet ", spec.name(), ": no done event"));
  }
  Progress(ctx, absl::StrFormat("  rebuild %s: |R1| = %d, |R2| = %d, |S| = %d, D = %.4g, %.2f s",
                                spec.name(), done->raw_rule_count(), done->incremental_rule_count(),
                                done->fractal_rule_count(), done->fractal_dimension(),
                                done->build_seconds()));
  return *done;
}

Scenario Shortened(Scenario s, bool quick, double quick_duration) {
  if (quick && quick_duration < s.duration) s.duration = quick_duration;
  return s;
}

absl::StatusOr<ControllerRun> RunController(const ExperimentContext& ctx, const Scenario& scenario,
                                            const std::string& label, const std::string& kind,
                                            const std::string& model_name,
                                            const std::string& tune) {
  if (kind != "nmpc" && kind != "pid" && kind != "pi") {
    return absl::InvalidArgumentError(absl::StrCat("kind: expected nmpc, pid or pi, got ", kind));
  }
  const Connection& c = *ctx.connection;
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(scenario.plant));
  PidDesignOptions pid;
  if (scenario.plant == "column") {
    pid.travel_weight = 0.5;         // docs/PLANTS.md §6: pure IAE chatters on the rate limit
    pid.tuner.max_evaluations = 30;  // 400-sample column runs: bounds `all`'s time
  }
  DcsRunOptions o;
  o.controller = kind;
  o.model = model_name;
  o.tune = tune;
  o.gap_samples = kGapSamples;
  FMPC_ASSIGN_OR_RETURN(DcsRunSummary run,
                        RunScenarioThroughServer(c, c, *model, scenario, o, std::move(pid)));
  ControllerRun out;
  out.label = label;
  out.result = std::move(run.result);
  out.tuning = run.nmpc.has_value() ? run.nmpc_tuning : run.design;
  out.nmpc = std::move(run.nmpc);
  const OutputMetrics& y = out.result.outputs.front();
  Progress(ctx, absl::StrFormat(
                    "  %-22s %s: IAE %.5g, max dev %.4g, settling %.0f%s", label, scenario.name,
                    y.iae, y.max_deviation, y.settling_time,
                    out.nmpc ? absl::StrFormat(", fallbacks %d (relaxed %d, shifted %d, held %d, "
                                               "ARX %d), p50 %.1f ms",
                                               out.nmpc->fallbacks(), out.nmpc->rung_count[2],
                                               out.nmpc->rung_count[3], out.nmpc->rung_count[4],
                                               out.nmpc->rung_count[5],
                                               out.nmpc->RoundTripQuantileMs(0.5))
                             : std::string()));
  return out;
}

namespace {

nlohmann::ordered_json OutputJson(const OutputMetrics& o) {
  return {{"name", o.name},
          {"iae", o.iae},
          {"ise", o.ise},
          {"max_deviation", o.max_deviation},
          {"settling_time", o.settling_time}};
}

nlohmann::ordered_json InputJson(const InputMetrics& i) {
  return {{"name", i.name}, {"travel", i.travel}, {"clamped_samples", i.clamped_samples}};
}

// The NMPC's moves and times: the round trip's median and the server's solve times.
void AppendNmpcJson(const RemoteNmpcStats& nmpc, nlohmann::ordered_json* json) {
  std::vector<double> solve = nmpc.solve_ms;
  std::sort(solve.begin(), solve.end());
  nlohmann::ordered_json& j = *json;
  j["moves"] = nmpc.moves;
  j["fallbacks"] = nmpc.fallbacks();
  j["moves_by_rung"] = {{"full_solve", nmpc.rung_count[1]},
                        {"relaxed_solve", nmpc.rung_count[2]},
                        {"shifted_plan", nmpc.rung_count[3]},
                        {"hold_last_input", nmpc.rung_count[4]},
                        {"arx", nmpc.rung_count[5]}};
  j["rule_set_version"] = nmpc.rule_set_version;
  j["optimize_p50_ms"] = nmpc.RoundTripQuantileMs(0.5);
  j["solve_median_ms"] = solve.empty() ? 0.0 : solve[solve.size() / 2];
  j["solve_max_ms"] = solve.empty() ? 0.0 : solve.back();
}

}  // namespace

nlohmann::ordered_json MetricsJsonOf(const ControllerRun& run) {
  const ClosedLoopResult& r = run.result;
  nlohmann::ordered_json outputs = nlohmann::ordered_json::array();
  for (const OutputMetrics& o : r.outputs) outputs.push_back(OutputJson(o));
  nlohmann::ordered_json inputs = nlohmann::ordered_json::array();
  for (const InputMetrics& i : r.inputs) inputs.push_back(InputJson(i));
  nlohmann::ordered_json json = {{"label", run.label},
                                 {"controller", r.controller},
                                 {"tuning", run.tuning},
                                 {"outputs", std::move(outputs)},
                                 {"inputs", std::move(inputs)}};
  if (run.nmpc.has_value()) AppendNmpcJson(*run.nmpc, &json);
  json.update(run.extra_json);
  return json;
}

absl::Status WriteJsonFile(const std::string& path, const nlohmann::ordered_json& json) {
  std::ofstream f(path);
  f << json.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace) << "\n";
  f.close();
  if (!f) return absl::InternalError(absl::StrCat("cannot write ", path));
  return absl::OkStatus();
}

absl::Status RunGnuplot(const ExperimentContext& ctx, const std::string& name,
                        const std::string& script) {
  const std::string gp = absl::StrCat(ctx.out, "/", name, ".gp");
  {
    std::ofstream f(gp);
    f << script;
    if (!f) return absl::InternalError(absl::StrCat("cannot write ", gp));
  }
  const std::string cmd = absl::StrCat("cd '", ctx.out, "' && gnuplot '", name, ".gp' 2>&1");
  FILE* p = ::popen(cmd.c_str(), "r");
  if (p == nullptr) return absl::InternalError("gnuplot: popen failed");
  std::string output;
  char buf[512];
  while (std::fgets(buf, sizeof buf, p) != nullptr) output += buf;
  const int rc = ::pclose(p);
  if (rc != 0) return absl::InternalError(absl::StrCat("gnuplot ", gp, " failed: ", output));
  return absl::OkStatus();
}

std::string ControllerColour(absl::string_view label) {
  // By the kind of controller the label names, so that a controller keeps its colour in every
  // panel and every figure; the most specific names first ("PID" before "PI").
  static constexpr std::pair<const char*, const char*> kColours[] = {
      {"fractal", "#1f77b4"},    {"raw", "#2ca02c"}, {"physical", "#9467bd"},
      {"true-model", "#9467bd"}, {"PID", "#d62728"}, {"PI", "#ff7f0e"},
      {"ARX", "#8c564b"}};
  for (const auto& [key, colour] : kColours) {
    if (absl::StrContains(label, key)) return colour;
  }
  return "#7f7f7f";
}

namespace {

// t, set point per controlled output, y (noise-free) per run and output, u per run and
// manipulated input, the disturbances, and with noise y as measured per run and output.
absl::Status WriteClosedLoopCsv(const std::string& csv, const Scenario& scenario,
                                const PlantModel& model, const std::vector<ControllerRun>& runs,
                                bool measured) {
  const std::vector<int>& outs = scenario.controlled_outputs;
  const std::vector<int>& ins = scenario.manipulated_inputs;
  auto out_name = [&](int j) { return model.outputs()[static_cast<size_t>(j)].name; };
  std::ofstream f(csv);
  f << "t";
  for (int j : outs) f << ",setpoint_" << out_name(j);
  for (const ControllerRun& r : runs) {
    for (int j : outs) f << "," << r.label << ":" << out_name(j);
  }
  for (const ControllerRun& r : runs) {
    for (int i : ins) f << "," << r.label << ":" << model.inputs()[static_cast<size_t>(i)].name;
  }
  for (const Tag& d : model.disturbances()) f << ",d_" << d.name;
  if (measured) {
    for (const ControllerRun& r : runs) {
      for (int j : outs) f << "," << r.label << ":" << out_name(j) << " measured";
    }
  }
  f << "\n";
  auto cell = [](const Trajectory& tr, const Eigen::MatrixXd& m, Eigen::Index row, Eigen::Index k) {
    return k < tr.t.size() ? absl::StrFormat(",%.9g", m(row, k)) : std::string(",");
  };
  const Trajectory& t0 = runs.front().result.trajectory;
  for (Eigen::Index k = 0; k < t0.t.size(); ++k) {
    f << absl::StrFormat("%.6g", t0.t[k]);
    for (int j : outs) f << absl::StrFormat(",%.9g", t0.setpoint(j, k));
    for (const ControllerRun& r : runs) {
      for (int j : outs) f << cell(r.result.trajectory, r.result.trajectory.y_true, j, k);
    }
    for (const ControllerRun& r : runs) {
      for (int i : ins) f << cell(r.result.trajectory, r.result.trajectory.u, i, k);
    }
    for (Eigen::Index d = 0; d < t0.d.rows(); ++d) f << absl::StrFormat(",%.9g", t0.d(d, k));
    if (measured) {
      for (const ControllerRun& r : runs) {
        for (int j : outs) f << cell(r.result.trajectory, r.result.trajectory.y_measured, j, k);
      }
    }
    f << "\n";
  }
  if (!f) return absl::InternalError(absl::StrCat("cannot write ", csv));
  return absl::OkStatus();
}

// One panel per controlled output and per manipulated input; each controller in its colour
// (ControllerColour) in every panel; with noise, each controller's measured output faintly
// (75 % transparent) behind its noise-free one.
std::string ClosedLoopScript(const std::string& name, const std::string& title,
                             const Scenario& scenario, const PlantModel& model,
                             const std::vector<ControllerRun>& runs, bool measured) {
  const int ny = static_cast<int>(scenario.controlled_outputs.size());
  const int nu = static_cast<int>(scenario.manipulated_inputs.size());
  const int nr = static_cast<int>(runs.size());
  const int nd = model.nd();
  const int panels = ny + nu;
  const std::string shown = measured ? title + " (faint: measured)" : title;
  std::string gp = absl::StrFormat(
      "set terminal pngcairo size 1000,%d font 'Sans,10'\nset output '%s.png'\n"
      "set datafile separator ','\nset key outside right\nset grid\n"
      "set multiplot layout %d,1 title %s\n",
      300 * panels, name, panels, GnuplotString(shown));
  auto colour = [&](int r) { return ControllerColour(runs[static_cast<size_t>(r)].label); };
  auto label = [&](int r) { return GnuplotString(runs[static_cast<size_t>(r)].label); };
  for (int j = 0; j < ny; ++j) {
    const Tag& tag =
        model.outputs()[static_cast<size_t>(scenario.controlled_outputs[static_cast<size_t>(j)])];
    absl::StrAppend(&gp, absl::StrFormat("set xlabel 't [%s]'\nset ylabel '%s [%s]'\nplot ",
                                         model.time_unit(), tag.name, tag.unit));
    if (measured) {
      for (int r = 0; r < nr; ++r) {
        const int column = 2 + ny + nr * ny + nr * nu + nd + r * ny + j;
        absl::StrAppend(&gp, absl::StrFormat("'%s.csv' using 1:%d with lines lw 1 lc rgb '#C0%s' "
                                             "notitle, ",
                                             name, column, colour(r).substr(1)));
      }
    }
    absl::StrAppend(&gp, absl::StrFormat("'%s.csv' using 1:%d with lines dt 2 lc rgb 'black' "
                                         "title 'set point'",
                                         name, 2 + j));
    for (int r = 0; r < nr; ++r) {
      absl::StrAppend(&gp, absl::StrFormat(", '' using 1:%d with lines lw 2 lc rgb '%s' title %s",
                                           2 + ny + r * ny + j, colour(r), label(r)));
    }
    absl::StrAppend(&gp, "\n");
  }
  for (int i = 0; i < nu; ++i) {
    const Tag& tag =
        model.inputs()[static_cast<size_t>(scenario.manipulated_inputs[static_cast<size_t>(i)])];
    absl::StrAppend(&gp, absl::StrFormat("set ylabel '%s [%s]'\nplot ", tag.name, tag.unit));
    for (int r = 0; r < nr; ++r) {
      absl::StrAppend(&gp, absl::StrFormat("%s'%s.csv' using 1:%d with steps lw 1.5 lc rgb '%s' "
                                           "title %s",
                                           r ? ", " : "", name, 2 + ny + nr * ny + r * nu + i,
                                           colour(r), label(r)));
    }
    absl::StrAppend(&gp, "\n");
  }
  absl::StrAppend(&gp, "unset multiplot\n");
  return gp;
}

// The figure's own members of NAME.json: what ran (the scenario) and every controller's metrics.
nlohmann::ordered_json FigureJson(const ExperimentContext& ctx, const Scenario& scenario,
                                  const std::string& name, const std::string& title,
                                  const std::vector<ControllerRun>& runs) {
  nlohmann::ordered_json controllers = nlohmann::ordered_json::array();
  for (const ControllerRun& run : runs) controllers.push_back(MetricsJsonOf(run));
  return {{"experiment", name},
          {"title", title},
          {"scenario", scenario.name},
          {"plant", scenario.plant},
          {"sample_period", scenario.sample_period},
          {"duration", scenario.duration},
          {"noise_percent", scenario.noise_percent},
          {"noise_seed", scenario.seed},
          {"quick", ctx.quick},
          {"controllers", std::move(controllers)}};
}

// Every run's IAE per controlled output, under the output's tag, appended to *iae.
void CollectIae(const Scenario& scenario, const PlantModel& model,
                const std::vector<ControllerRun>& runs, std::vector<ControllerIae>* iae) {
  for (const ControllerRun& run : runs) {
    ControllerIae c{run.label, {}, {}};
    for (size_t j = 0; j < scenario.controlled_outputs.size(); ++j) {
      const int o = scenario.controlled_outputs[j];
      c.outputs.push_back(model.outputs()[static_cast<size_t>(o)].name);
      c.iae.push_back(run.result.outputs[j].iae);
    }
    iae->push_back(std::move(c));
  }
}

}  // namespace

absl::StatusOr<std::string> WriteClosedLoopFigure(const ExperimentContext& ctx,
                                                  const Scenario& scenario, const std::string& name,
                                                  const std::string& title,
                                                  const std::vector<ControllerRun>& runs,
                                                  const nlohmann::ordered_json& extra_json) {
  if (runs.empty()) return absl::InvalidArgumentError("runs: empty");
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(scenario.plant));
  const bool measured = scenario.noise_percent > 0.0;
  FMPC_RETURN_IF_ERROR(WriteClosedLoopCsv(absl::StrCat(ctx.out, "/", name, ".csv"), scenario,
                                          *model, runs, measured));
  FMPC_RETURN_IF_ERROR(
      RunGnuplot(ctx, name, ClosedLoopScript(name, title, scenario, *model, runs, measured)));
  if (ctx.iae != nullptr) CollectIae(scenario, *model, runs, ctx.iae);
  nlohmann::ordered_json json = FigureJson(ctx, scenario, name, title, runs);
  json.update(extra_json);
  FMPC_RETURN_IF_ERROR(WriteJsonFile(absl::StrCat(ctx.out, "/", name, ".json"), json));
  std::string line = name;
  for (const ControllerRun& r : runs) {
    absl::StrAppend(&line, absl::StrFormat(" | %s IAE=%.4g", r.label, r.result.outputs[0].iae));
    if (scenario.controlled_outputs.size() > 1) {
      absl::StrAppend(&line, absl::StrFormat("/%.4g", r.result.outputs[1].iae));
    }
  }
  return line;
}

}  // namespace fmpc
