#include "experiments/experiments.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "core/fractal/fractal_dimension.h"
#include "core/fractal/fractal_reducer.h"
#include "core/fractal/incremental_rules.h"
#include "experiments/physical_baseline.h"
#include "nlohmann/json.hpp"
#include "plants/dcs/historian_stream.h"
#include "plants/plant_registry.h"

namespace fmpc {
namespace {

using v1::PREDICTOR_VARIANT_CONTEXT;
using v1::PREDICTOR_VARIANT_RAW;
using v1::SIMILARITY_MODE_JOINT;
using v1::SIMILARITY_MODE_OUTPUTS;

std::string Tune(const ExperimentContext& ctx) { return ctx.quick ? "simc" : "iae"; }

nlohmann::ordered_json BuildJson(const v1::BuildStatistics& b) {
  return {{"raw_rules", b.raw_rule_count()},
          {"incremental_rules", b.incremental_rule_count()},
          {"fractal_rules", b.fractal_rule_count()},
          {"quiescent", b.quiescent_rule_count()},
          {"fractal_dimension", b.fractal_dimension()},
          {"r_memory_bytes", b.r_memory_bytes()},
          {"s_memory_bytes", b.s_memory_bytes()},
          {"r_blob_bytes", b.r_blob_bytes()},
          {"s_blob_bytes", b.s_blob_bytes()},
          {"build_seconds", b.build_seconds()}};
}

// ---------------------------------------------------------------------------------------------
// Identification plans (the disturbance values used are listed in every JSON).

// SISO CSTR: docs/CONTROL.md's run, APRBS on T_i 420 ± 15 K at A_i = 1.00 only.
IdentifyRun CstrIdent(const ExperimentContext& ctx, int samples = 4000) {
  IdentifyRun r;
  r.center = {420.0};
  r.amplitude = {15.0};
  r.disturbance_values = {1.0};
  r.samples = ctx.quick ? std::min(samples, 1200) : samples;
  r.seed = 0;  // the scenario's: the identification run of the test and the quick start
  return r;
}

// Jacketed CSTR: q, q_c ± 8 L/min at C_Af = 1.0 only (the +5 % of Fig. 9 is never seen).
IdentifyRun JacketedIdent(const ExperimentContext& ctx) {
  IdentifyRun r;
  r.disturbance_values = {1.0};
  r.samples = ctx.quick ? 600 : 3000;
  r.seed = 12;
  return r;
}

// Column: L (and V for MIMO) ± 3 % at x_F = 0.3 only (Figs. 10–14 run at 0.2 / 0.25).
// SISO: V is barely excited (±1 gmol/min), as the SISO loop holds it.
IdentifyRun ColumnIdent(const ExperimentContext& ctx, bool mimo) {
  IdentifyRun r;
  r.disturbance_values = {0.3};
  r.samples = ctx.quick ? 150 : 1500;
  r.seed = 13;
  if (!mimo) r.amplitude = {0.03 * 15128.0, 1.0};
  return r;
}

// The loops the figures and Table 3 run on.
enum class Loop { kCstr, kJacketedCstr, kColumnSiso, kColumnMimo };

struct LoopSetup {
  std::string plant;
  double quick_duration;  // the closed loop's length with --quick
  IdentifyRun ident;
};

LoopSetup SetupOf(const ExperimentContext& ctx, Loop loop) {
  switch (loop) {
    case Loop::kCstr:
      return {"cstr", 300.0, CstrIdent(ctx)};
    case Loop::kJacketedCstr:
      return {"jacketed_cstr", 1.0, JacketedIdent(ctx)};
    case Loop::kColumnSiso:
      return {"column", 12.0, ColumnIdent(ctx, false)};
    case Loop::kColumnMimo:
      break;
  }
  return {"column", 12.0, ColumnIdent(ctx, true)};
}

// ---------------------------------------------------------------------------------------------
// Rule-based NMPC on one scenario: identify, build fractal (and raw) models, run them and the
// baselines, write the figure.

struct Variant {
  std::string label;
  SpecChoice choice;
};

// Creates the variant's model and builds its rule set over the identification run; sets
// `"label": BuildStatistics` in the JSON object `rule_sets`.
absl::StatusOr<v1::ModelSpec> BuildVariant(const ExperimentContext& ctx, const Scenario& scenario,
                                           const IdentifySummary& id, const Variant& v,
                                           nlohmann::ordered_json* rule_sets) {
  FMPC_ASSIGN_OR_RETURN(v1::ModelSpec spec, MakeSpec(scenario, v.choice));
  FMPC_ASSIGN_OR_RETURN(v1::BuildStatistics b, BuildModel(ctx, spec, id.from_us, id.to_us + 1));
  (*rule_sets)[v.label] = BuildJson(b);
  return spec;
}

Variant Fractal(const std::string& fig, Estimation estimation = Estimation::kPaper,
                ChiNeighbourhood chi = ChiNeighbourhood::kRanked) {
  return {"fractal NMPC",
          {"exp_" + fig + "_fractal", PREDICTOR_VARIANT_CONTEXT, SIMILARITY_MODE_JOINT,
           v1::TNORM_MIN, estimation, chi}};
}
// The χ the other figures plot, beside a figure that plots the smooth one.
Variant FractalRanked(const std::string& fig, Estimation estimation) {
  Variant v = Fractal(fig, estimation, ChiNeighbourhood::kRanked);
  v.label = "fractal NMPC, ranked neighbourhood (16 nearest representatives)";
  v.choice.name += "_ranked";
  return v;
}
// The plotted model as the paper runs it, beside a figure whose plotted model does not.
Variant FractalAsThePaper(const std::string& fig) {
  return {"fractal NMPC, the paper's estimation (NONE, moves nearly free)",
          {"exp_" + fig + "_fractal_paper", PREDICTOR_VARIANT_CONTEXT, SIMILARITY_MODE_JOINT,
           v1::TNORM_MIN, Estimation::kPaper}};
}
Variant Raw(const std::string& fig) {
  return {"raw-rule NMPC",
          {"exp_" + fig + "_raw", PREDICTOR_VARIANT_RAW, SIMILARITY_MODE_JOINT, v1::TNORM_MIN}};
}
// τ mode × t-norm; the plotted model is (joint, min).
std::vector<Variant> Ablation(const std::string& fig, bool quick, bool full, ChiNeighbourhood chi) {
  std::vector<Variant> v;
  const std::pair<v1::SimilarityMode, const char*> modes[] = {{SIMILARITY_MODE_JOINT, "joint"},
                                                              {SIMILARITY_MODE_OUTPUTS, "outputs"}};
  const std::pair<v1::TNorm, const char*> norms[] = {
      {v1::TNORM_MIN, "min"}, {v1::TNORM_PRODUCT, "product"}, {v1::TNORM_SOFT_MIN, "softmin"}};
  for (const auto& [mode, mname] : modes) {
    for (const auto& [norm, nname] : norms) {
      if (mode == SIMILARITY_MODE_JOINT && norm == v1::TNORM_MIN) continue;  // the main curve
      if (quick && !(mode == SIMILARITY_MODE_OUTPUTS && norm == v1::TNORM_MIN)) continue;
      // The column figures (400 samples each) keep three of the five to bound `all`'s time.
      if (!full && mode == SIMILARITY_MODE_OUTPUTS && norm != v1::TNORM_MIN) continue;
      v.push_back({absl::StrCat("tau=", mname, " tnorm=", nname),
                   {absl::StrCat("exp_", fig, "_", mname, "_", nname), PREDICTOR_VARIANT_CONTEXT,
                    mode, norm, Estimation::kPaper, chi}});
    }
  }
  return v;
}

enum class RuleModels { kFractal, kFractalAndRaw };  // the plotted ones
// Ablation's runs: none, all (full) or the column figures' three (reduced).
enum class AblationRuns { kNone, kFull, kReduced };

// A closed-loop figure on the scenario of its name: the rule models against the baseline; the
// ablation runs are listed in the JSON, not plotted.
struct Fig {
  const char* name;
  const char* title;
  Loop loop;
  RuleModels models;
  const char* baseline;  // "pid", "pi", "physical"; "" = none
  AblationRuns ablation;
  // The plotted fractal model's; any other than the paper's adds the paper's to the ablation.
  Estimation estimation = Estimation::kPaper;
  // The plotted χ's (and its ablation's); the smooth one adds the ranked one to the ablation.
  ChiNeighbourhood chi = ChiNeighbourhood::kRanked;
};

absl::StatusOr<ControllerRun> RunBaseline(const ExperimentContext& ctx, const Scenario& scenario,
                                          const std::string& b) {
  if (b == "physical") return PhysicalModelRun(ctx, scenario);
  return RunController(ctx, scenario, b == "pid" ? "PID" : "PI", b, "", Tune(ctx));
}

// The identification a closed-loop figure's rule models were built from.
nlohmann::ordered_json IdentificationJson(const ExperimentContext& ctx, const LoopSetup& loop,
                                          const IdentifySummary& id) {
  return {{"plant", loop.plant},
          {"disturbance_values", loop.ident.disturbance_values},
          {"seed_offset", ctx.seed_offset},
          {"samples_per_segment", loop.ident.samples},
          {"historian_samples", id.samples_sent}};
}

absl::StatusOr<std::string> RunFig(const ExperimentContext& ctx, const Fig& fig) {
  const LoopSetup loop = SetupOf(ctx, fig.loop);
  FMPC_ASSIGN_OR_RETURN(Scenario base, FindScenario(fig.name));
  const Scenario scenario = Shortened(base, ctx.quick, loop.quick_duration);
  FMPC_ASSIGN_OR_RETURN(IdentifySummary id, Identify(ctx, loop.plant, loop.ident));
  std::vector<ControllerRun> runs;
  nlohmann::ordered_json rule_sets = nlohmann::ordered_json::object();
  auto build_and_run = [&](const Variant& v) -> absl::StatusOr<ControllerRun> {
    FMPC_ASSIGN_OR_RETURN(v1::ModelSpec spec, BuildVariant(ctx, scenario, id, v, &rule_sets));
    return RunController(ctx, scenario, v.label, "nmpc", spec.name(), "");
  };
  std::vector<Variant> rule_models = {Fractal(fig.name, fig.estimation, fig.chi)};
  if (fig.models == RuleModels::kFractalAndRaw) rule_models.push_back(Raw(fig.name));
  for (const Variant& v : rule_models) {
    FMPC_ASSIGN_OR_RETURN(ControllerRun r, build_and_run(v));
    runs.push_back(std::move(r));
  }
  // The plant's own equations use no identification data: one run serves every seed.
  const std::string baseline = fig.baseline;
  if (!baseline.empty() && !(baseline == "physical" && ctx.seed_offset != 0)) {
    FMPC_ASSIGN_OR_RETURN(ControllerRun r, RunBaseline(ctx, scenario, baseline));
    runs.push_back(std::move(r));
  }
  std::vector<Variant> ablation_runs =
      fig.ablation == AblationRuns::kNone
          ? std::vector<Variant>{}
          : Ablation(fig.name, ctx.quick, fig.ablation == AblationRuns::kFull, fig.chi);
  if (fig.estimation != Estimation::kPaper) ablation_runs.push_back(FractalAsThePaper(fig.name));
  if (fig.chi != ChiNeighbourhood::kRanked) {
    ablation_runs.push_back(FractalRanked(fig.name, fig.estimation));
  }
  nlohmann::ordered_json ablation = nlohmann::ordered_json::array();
  for (const Variant& v : ablation_runs) {
    FMPC_ASSIGN_OR_RETURN(ControllerRun r, build_and_run(v));
    ablation.push_back(MetricsJsonOf(r));
  }
  // Beside the wrong physical model, the true one (once: it uses no identification data).
  if (baseline == "physical" && ctx.seed_offset == 0) {
    FMPC_ASSIGN_OR_RETURN(ControllerRun r,
                          PhysicalModelRun(ctx, scenario, PhysicalModelCase::kTrue));
    ablation.push_back(MetricsJsonOf(r));
  }
  nlohmann::ordered_json extra = nlohmann::ordered_json::object();
  extra["rule_sets"] = std::move(rule_sets);
  if (!ablation.empty()) extra["ablation"] = std::move(ablation);
  extra["identification"] = IdentificationJson(ctx, loop, id);
  return WriteClosedLoopFigure(ctx, scenario, fig.name, fig.title, runs, extra);
}

// The registry's entry of a closed-loop figure (what --seeds repeats).
ExperimentEntry ClosedLoop(const Fig& fig) {
  return {fig.name, [fig](const ExperimentContext& ctx) { return RunFig(ctx, fig); }, true};
}

// ---------------------------------------------------------------------------------------------
// Fig. 10: on-line tracking of x_D at x_F = 0.2 by Control.Predict with rule sets built at 0.3.

// The SISO loop the predictions follow, under the plant's tag names.
struct TrackedLoop {
  int out = 0;  // controlled output
  int in = 0;   // manipulated input
  std::string ytag, utag;
};

absl::StatusOr<TrackedLoop> LoopOf(const Scenario& scenario) {
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel(scenario.plant));
  TrackedLoop loop;
  loop.out = scenario.controlled_outputs[0];
  loop.in = scenario.manipulated_inputs[0];
  loop.ytag = model->outputs()[static_cast<size_t>(loop.out)].name;
  loop.utag = model->inputs()[static_cast<size_t>(loop.in)].name;
  return loop;
}

// The models' orders (MakeSpec) and the prediction's horizon.
constexpr int kTrackOutputOrder = 3, kTrackInputOrder = 3, kTrackHorizon = 1;

// The window at sample k: y_{k−n} … y_k (as measured) and u_{k−m} … u_{k−1}.
v1::Window WindowAt(const Trajectory& tr, const TrackedLoop& loop, Eigen::Index k) {
  v1::Window w;
  auto* ys = w.add_series();
  ys->set_tag(loop.ytag);
  for (Eigen::Index j = k - kTrackOutputOrder; j <= k; ++j) {
    ys->add_values(tr.y_measured(loop.out, j));
  }
  auto* us = w.add_series();
  us->set_tag(loop.utag);
  for (Eigen::Index j = k - kTrackInputOrder; j < k; ++j) us->add_values(tr.u(loop.in, j));
  return w;
}

// Control.Predict of y_{k+1} by `model` from window `w` with u_k as the plan.
absl::StatusOr<double> PredictNext(const ExperimentContext& ctx, const std::string& model,
                                   const v1::Window& w, const TrackedLoop& loop, double u_k,
                                   Eigen::Index k) {
  v1::PredictRequest request;
  request.set_model(model);
  request.set_horizon(kTrackHorizon);
  auto* plan = request.add_planned_inputs();
  plan->set_tag(loop.utag);
  plan->add_values(u_k);
  *request.mutable_window() = w;
  v1::PredictResponse response;
  auto context = ctx.connection->NewContext();
  const grpc::Status s = ctx.connection->control().Predict(context.get(), request, &response);
  if (!s.ok()) {
    return absl::Status(FromGrpcStatus(s).code(), absl::StrCat("Predict ", request.model(),
                                                               " k=", k, ": ", s.error_message()));
  }
  return response.predicted_outputs(0).values(0);
}

// Per model: the one-step prediction of every sample (NaN where none was made) and the squared
// errors against the plant's true output.
struct OneStepTrack {
  std::vector<std::vector<double>> prediction;
  std::vector<double> sq;
  std::vector<int> count;

  double Rmse(size_t v) const { return count[v] ? std::sqrt(sq[v] / count[v]) : std::nan(""); }
};

// Every sample with a full window and a next sample, each model in turn.
absl::StatusOr<OneStepTrack> TrackOneStep(const ExperimentContext& ctx, const Trajectory& tr,
                                          const TrackedLoop& loop,
                                          const std::vector<Variant>& models) {
  const Eigen::Index samples = tr.t.size();
  OneStepTrack track;
  track.prediction.assign(models.size(),
                          std::vector<double>(static_cast<size_t>(samples), std::nan("")));
  track.sq.assign(models.size(), 0.0);
  track.count.assign(models.size(), 0);
  for (Eigen::Index k = std::max(kTrackOutputOrder, kTrackInputOrder); k + kTrackHorizon < samples;
       ++k) {
    const v1::Window w = WindowAt(tr, loop, k);
    for (size_t v = 0; v < models.size(); ++v) {
      FMPC_ASSIGN_OR_RETURN(const double yhat,
                            PredictNext(ctx, models[v].choice.name, w, loop, tr.u(loop.in, k), k));
      track.prediction[v][static_cast<size_t>(k + 1)] = yhat;
      const double e = yhat - tr.y_true(loop.out, k + 1);
      track.sq[v] += e * e;
      ++track.count[v];
    }
  }
  return track;
}

void WriteFig10Csv(const std::string& path, const Trajectory& tr, int out,
                   const OneStepTrack& track) {
  std::ofstream f(path);
  f << "t,x_D_plant,fractal_prediction,raw_prediction,x_F\n";
  for (Eigen::Index k = 0; k < tr.t.size(); ++k) {
    f << absl::StrFormat("%.6g,%.9g", tr.t[k], tr.y_true(out, k));
    for (const std::vector<double>& prediction : track.prediction) {
      const double p = prediction[static_cast<size_t>(k)];
      f << (std::isfinite(p) ? absl::StrFormat(",%.9g", p) : std::string(","));
    }
    f << absl::StrFormat(",%.6g\n", tr.d(0, k));
  }
}

std::string Fig10Script() {
  return "set terminal pngcairo size 1000,500 font 'Sans,10'\nset output 'fig10.png'\n"
         "set datafile separator ','\nset key outside right\nset grid\n"
         "set title 'Fig. 10: one-step prediction of x_D at x_F = 0.2, rules built at x_F = 0.3'\n"
         "set xlabel 't [min]'\nset ylabel 'x_D [mol/mol]'\n"
         "plot 'fig10.csv' using 1:2 with lines lw 2 lc rgb 'black' title 'plant', "
         "'' using 1:3 with points pt 7 ps 0.5 lc rgb '" +
         ControllerColour("fractal") +
         "' title 'fractal S (Predict)', "
         "'' using 1:4 with points pt 5 ps 0.5 lc rgb '" +
         ControllerColour("raw") + "' title 'raw R1 (Predict)'\n";
}

absl::Status WriteFig10Json(const ExperimentContext& ctx, const OneStepTrack& track,
                            const nlohmann::ordered_json& rule_sets, const IdentifyRun& ir,
                            const ControllerRun& pi) {
  const nlohmann::ordered_json json = {
      {"experiment", "fig10"},
      {"quick", ctx.quick},
      {"one_step_rmse", {{"fractal", track.Rmse(0)}, {"raw", track.Rmse(1)}}},
      {"predictions", track.count[0]},
      {"rule_sets", rule_sets},
      {"identification",
       {{"disturbance_values", ir.disturbance_values}, {"samples_per_segment", ir.samples}}},
      {"controllers", nlohmann::ordered_json::array({MetricsJsonOf(pi)})}};
  return WriteJsonFile(absl::StrCat(ctx.out, "/fig10.json"), json);
}

absl::StatusOr<std::string> Fig10(const ExperimentContext& ctx) {
  const LoopSetup setup = SetupOf(ctx, Loop::kColumnSiso);
  FMPC_ASSIGN_OR_RETURN(Scenario base, FindScenario("fig10"));
  const Scenario scenario = Shortened(base, ctx.quick, setup.quick_duration);
  FMPC_ASSIGN_OR_RETURN(IdentifySummary id, Identify(ctx, setup.plant, setup.ident));
  const std::vector<Variant> models = {Fractal("fig10"), Raw("fig10")};
  nlohmann::ordered_json rule_sets = nlohmann::ordered_json::object();
  for (const Variant& v : models) {
    FMPC_RETURN_IF_ERROR(BuildVariant(ctx, scenario, id, v, &rule_sets).status());
  }
  // The run the predictors track: the plant under PI (tuned by SIMC) through x_F 0.3 -> 0.2.
  FMPC_ASSIGN_OR_RETURN(ControllerRun pi, RunController(ctx, scenario, "PI", "pi", "", "simc"));
  const Trajectory& tr = pi.result.trajectory;
  FMPC_ASSIGN_OR_RETURN(const TrackedLoop loop, LoopOf(scenario));
  FMPC_ASSIGN_OR_RETURN(const OneStepTrack track, TrackOneStep(ctx, tr, loop, models));
  WriteFig10Csv(absl::StrCat(ctx.out, "/fig10.csv"), tr, loop.out, track);
  FMPC_RETURN_IF_ERROR(RunGnuplot(ctx, "fig10", Fig10Script()));
  FMPC_RETURN_IF_ERROR(WriteFig10Json(ctx, track, rule_sets, setup.ident, pi));
  return absl::StrFormat("fig10 | one-step RMSE of x_D: fractal %.4g, raw %.4g (%d predictions)",
                         track.Rmse(0), track.Rmse(1), track.count[0]);
}

// ---------------------------------------------------------------------------------------------
// Figs. 5 and 6: rules from one long CSTR identification run, built by the service; the plot
// points of eq. 12 from the same data in process (BuildStatistics carries D, not the points).

struct CstrRuleData {
  IdentifySummary id;
  IncrementalRules rules;
  int64_t ts_us = 15'000'000;
  v1::ModelSpec spec;  // the figure's model on fig7's loop: τ outputs mode, min t-norm
  std::vector<double> disturbance_values;  // of the identification run
};

// The identification of Figs. 5 and 6; `note` (may be empty) says where the numbers come from.
nlohmann::ordered_json CstrIdentificationJson(const CstrRuleData& data, const std::string& note) {
  nlohmann::ordered_json json = {{"plant", "cstr"},
                                 {"disturbance_values", data.disturbance_values}};
  if (!note.empty()) json["note"] = note;
  return json;
}

absl::StatusOr<CstrRuleData> CstrRules(const ExperimentContext& ctx, const std::string& fig,
                                       int samples) {
  CstrRuleData d;
  IdentifyRun r = CstrIdent(ctx, samples);
  r.samples = samples;
  FMPC_ASSIGN_OR_RETURN(d.id, Identify(ctx, "cstr", r));
  d.disturbance_values = r.disturbance_values;
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PlantModel> model, MakePlantModel("cstr"));
  const Trajectory& tr = d.id.trajectories.at(0);
  ScaledSegment seg;
  seg.y.resize(tr.t.size(), 1);
  seg.u.resize(tr.t.size(), 1);
  for (Eigen::Index k = 0; k < tr.t.size(); ++k) {
    seg.y(k, 0) = (tr.y_measured(0, k) - 0.40) / 0.16;
    seg.u(k, 0) = (tr.u(0, k) - model->inputs()[0].lo) / model->inputs()[0].span();
  }
  FMPC_ASSIGN_OR_RETURN(d.rules, ExtractIncrementalRules({seg}, IncrementalLayout{1, 1, 3, 3}));
  FMPC_ASSIGN_OR_RETURN(Scenario fig7, FindScenario("fig7"));
  const SpecChoice choice{absl::StrCat("exp_", fig), PREDICTOR_VARIANT_CONTEXT,
                          SIMILARITY_MODE_OUTPUTS, v1::TNORM_MIN};
  FMPC_ASSIGN_OR_RETURN(d.spec, MakeSpec(fig7, choice));
  return d;
}

IncrementalRules FirstRules(const IncrementalRules& r, int count) {
  IncrementalRules out;
  out.layout = r.layout;
  const int c = std::min(count, r.size());
  out.x = r.x.leftCols(c);
  out.u_level = r.u_level.leftCols(c);
  out.y_level = r.y_level.leftCols(c);
  return out;
}

// One rule count of Fig. 5: the service's BuildStatistics and the in-process reduction's D.
nlohmann::ordered_json Fig5CaseJson(int rules, const v1::BuildStatistics& service,
                                    const FractalRuleSet& s, const FractalDimensionReport& rep,
                                    const DimensionPlot& largest_pattern) {
  const nlohmann::ordered_json in_process = {
      {"fractal_rules", s.size()},
      {"dimension_overall", rep.overall.dimension},
      {"removed_overall", rep.overall.removed},
      {"dimension_largest_pattern", largest_pattern.dimension},
      {"largest_pattern_removed", largest_pattern.removed}};
  return {{"rules", rules}, {"service", BuildJson(service)}, {"in_process", in_process}};
}

absl::StatusOr<std::string> Fig5(const ExperimentContext& ctx) {
  const std::vector<int> sizes =
      ctx.quick ? std::vector<int>{1000, 2000} : std::vector<int>{1000, 10000};
  FMPC_ASSIGN_OR_RETURN(CstrRuleData data, CstrRules(ctx, "fig5", sizes.back() + 10));
  const v1::ModelSpec& spec = data.spec;
  std::ofstream csv(absl::StrCat(ctx.out, "/fig5.csv"));
  csv << "rules,set,ln_M,ln_N\n";
  nlohmann::ordered_json cases = nlohmann::ordered_json::array();
  std::string line = "fig5";
  std::string plots;
  for (size_t i = 0; i < sizes.size(); ++i) {
    const int n = sizes[i];
    // Through the service: the rule set of the first n + 4 samples (n rules).
    const int64_t to = data.id.from_us + static_cast<int64_t>(n + 4) * data.ts_us;
    FMPC_ASSIGN_OR_RETURN(
        v1::BuildStatistics b,
        BuildModel(ctx, spec, data.id.from_us, to + 1, v1::SIMILARITY_MODE_UNSPECIFIED, i == 0));
    // In process, same data: the plot points.
    FractalOptions fo;
    fo.mode = SimilarityMode::kOutputs;
    fo.epsilon = 0.05;
    fo.eta = 1e-4;
    const IncrementalRules r = FirstRules(data.rules, n);
    FMPC_ASSIGN_OR_RETURN(FractalRuleSet s, ReduceRules(r, fo));
    const FractalDimensionReport rep = ComputeFractalDimension(s);
    // The largest group: one control pattern (the paper's "same control actions").
    size_t best = 0;
    for (size_t g = 0; g < rep.per_group.size(); ++g) {
      if (rep.per_group[g].removed > rep.per_group[best].removed) best = g;
    }
    const DimensionPlot& grp = rep.per_group.empty() ? rep.overall : rep.per_group[best];
    for (const auto& [label, p] :
         {std::pair<const char*, const DimensionPlot*>{"overall", &rep.overall},
          {"pattern", &grp}}) {
      for (size_t k = 0; k < p->ln_m.size(); ++k) {
        csv << n << "," << label << "," << absl::StrFormat("%.6g,%.6g\n", p->ln_m[k], p->ln_n[k]);
      }
    }
    cases.push_back(Fig5CaseJson(n, b, s, rep, grp));
    absl::StrAppend(&line, absl::StrFormat(" | %d rules: D(service) = %.4g, D(pattern) = %.4g", n,
                                           b.fractal_dimension(), grp.dimension));
    absl::StrAppend(
        &plots, i ? ", " : "",
        absl::StrFormat("'fig5.csv' using ($1==%d && strcol(2) eq 'overall' ? $3 : "
                        "1/0):4 with points pt %d title '%d rules, all patterns', "
                        "'' using ($1==%d && strcol(2) eq 'pattern' ? $3 : 1/0):4 "
                        "with points pt %d title '%d rules, one pattern'",
                        n, 7 + 2 * static_cast<int>(i), n, n, 6 + 2 * static_cast<int>(i), n));
  }
  csv.close();
  const nlohmann::ordered_json json = {
      {"experiment", "fig5"},
      {"mode", "outputs"},
      {"cases", std::move(cases)},
      {"identification",
       CstrIdentificationJson(data,
                              "D from BuildStatistics; plot points computed in process "
                              "from the same streamed samples")}};
  FMPC_RETURN_IF_ERROR(WriteJsonFile(absl::StrCat(ctx.out, "/fig5.json"), json));
  FMPC_RETURN_IF_ERROR(RunGnuplot(
      ctx, "fig5",
      absl::StrCat("set terminal pngcairo size 900,600 font 'Sans,10'\nset output 'fig5.png'\n"
                   "set datafile separator ','\nset key top left\nset grid\n"
                   "set title 'Fig. 5: ln N(M) against ln M (eq. 12), SISO CSTR, tau outputs "
                   "mode'\nset xlabel 'ln M'\nset ylabel 'ln N (rules removed, magnification <= "
                   "M)'\nplot ",
                   plots, "\n")));
  return line;
}

absl::StatusOr<std::string> Fig6(const ExperimentContext& ctx) {
  const std::vector<int> sizes =
      ctx.quick ? std::vector<int>{250, 500, 1000, 2000}
                : std::vector<int>{500, 1000, 2000, 3000, 5000, 7500, 10000, 15000, 20000};
  FMPC_ASSIGN_OR_RETURN(CstrRuleData data, CstrRules(ctx, "fig6", sizes.back() + 10));
  const v1::ModelSpec& spec = data.spec;
  std::ofstream csv(absl::StrCat(ctx.out, "/fig6.csv"));
  csv << "R,S_outputs,S_joint,S_largest_pattern,R_largest_pattern\n";
  nlohmann::ordered_json points = nlohmann::ordered_json::array();
  int last_s = 0;
  for (size_t i = 0; i < sizes.size(); ++i) {
    const int n = sizes[i];
    const int64_t to = data.id.from_us + static_cast<int64_t>(n + 4) * data.ts_us;
    FMPC_ASSIGN_OR_RETURN(v1::BuildStatistics bo, BuildModel(ctx, spec, data.id.from_us, to + 1,
                                                             SIMILARITY_MODE_OUTPUTS, i == 0));
    FMPC_ASSIGN_OR_RETURN(v1::BuildStatistics bj, BuildModel(ctx, spec, data.id.from_us, to + 1,
                                                             SIMILARITY_MODE_JOINT, false));
    // Per control pattern (docs/DESIGN.md §4: Figs. 5–6 are per pattern): the largest group, in
    // process.
    FractalOptions fo;
    fo.mode = SimilarityMode::kOutputs;
    FMPC_ASSIGN_OR_RETURN(FractalRuleSet s, ReduceRules(FirstRules(data.rules, n), fo));
    std::vector<int64_t> reps(static_cast<size_t>(s.group_count()), 0);
    std::vector<int64_t> members(static_cast<size_t>(s.group_count()), 0);
    for (int k = 0; k < s.size(); ++k) {
      ++reps[static_cast<size_t>(s.group[static_cast<size_t>(k)])];
      members[static_cast<size_t>(s.group[static_cast<size_t>(k)])] +=
          s.count[static_cast<size_t>(k)];
    }
    size_t g = 0;
    for (size_t q = 0; q < members.size(); ++q) {
      if (members[q] > members[g]) g = q;
    }
    csv << bo.incremental_rule_count() << "," << bo.fractal_rule_count() << ","
        << bj.fractal_rule_count() << "," << reps[g] << "," << members[g] << "\n";
    points.push_back({{"R", bo.incremental_rule_count()},
                      {"S_outputs", bo.fractal_rule_count()},
                      {"S_joint", bj.fractal_rule_count()},
                      {"largest_pattern_R", members[g]},
                      {"largest_pattern_S", reps[g]}});
    last_s = static_cast<int>(bo.fractal_rule_count());
  }
  csv.close();
  const nlohmann::ordered_json json = {{"experiment", "fig6"},
                                       {"points", std::move(points)},
                                       {"identification", CstrIdentificationJson(data, "")}};
  FMPC_RETURN_IF_ERROR(WriteJsonFile(absl::StrCat(ctx.out, "/fig6.json"), json));
  FMPC_RETURN_IF_ERROR(RunGnuplot(
      ctx, "fig6",
      "set terminal pngcairo size 900,600 font 'Sans,10'\nset output 'fig6.png'\n"
      "set datafile separator ','\nset key top left\nset grid\n"
      "set title 'Fig. 6: |S| against |R|, SISO CSTR (RebuildRuleSet)'\n"
      "set xlabel '|R| (incremental rules)'\nset ylabel '|S|'\n"
      "plot 'fig6.csv' using 1:2 with linespoints pt 7 title 'tau outputs mode (all patterns)', "
      "'' using 1:3 with linespoints pt 5 title 'tau joint mode', "
      "'' using 5:4 with linespoints pt 9 title 'largest control pattern (|R| of that pattern "
      "on x)'\n"));
  return absl::StrFormat("fig6 | |R| up to %d: |S| (outputs mode) = %d", sizes.back(), last_s);
}

// ---------------------------------------------------------------------------------------------
// Table 3: memory of R and S and CPU time per move with each, four cases, through the service.

struct Table3Case {
  const char* label;
  const char* scenario;
  Loop loop;
  double paper[4];  // MB R, s R, MB S, s S
};

// Index 0: the raw model R, 1: the fractal model S.
struct Table3Row {
  double mem[2] = {0, 0};  // MB
  double cpu[2] = {0, 0};  // median server solve time per move, s
  int64_t rules[2] = {0, 0};
  int moves_timed = 0;
  std::vector<double> disturbance_values;  // of the identification run
};

// Builds both models of case `idx` over its identification run and times a short closed loop
// with each.
absl::StatusOr<Table3Row> MeasureTable3Case(const ExperimentContext& ctx, const Table3Case& c,
                                            int idx) {
  const LoopSetup setup = SetupOf(ctx, c.loop);
  FMPC_ASSIGN_OR_RETURN(Scenario base, FindScenario(c.scenario));
  const Scenario s = Shortened(base, true, (ctx.quick ? 4 : 30) * base.sample_period);
  FMPC_ASSIGN_OR_RETURN(IdentifySummary id, Identify(ctx, setup.plant, setup.ident));
  Table3Row row;
  row.moves_timed = static_cast<int>(s.samples());
  row.disturbance_values = setup.ident.disturbance_values;
  for (int v = 0; v < 2; ++v) {
    const std::string tag = absl::StrCat("exp_table3_", idx, v == 0 ? "_raw" : "_fractal");
    SpecChoice choice{tag, v == 0 ? PREDICTOR_VARIANT_RAW : PREDICTOR_VARIANT_CONTEXT,
                      SIMILARITY_MODE_JOINT, v1::TNORM_MIN};
    FMPC_ASSIGN_OR_RETURN(v1::ModelSpec spec, MakeSpec(s, choice));
    FMPC_ASSIGN_OR_RETURN(v1::BuildStatistics b, BuildModel(ctx, spec, id.from_us, id.to_us + 1));
    FMPC_ASSIGN_OR_RETURN(ControllerRun run,
                          RunController(ctx, s, v == 0 ? "R" : "S", "nmpc", tag, ""));
    std::vector<double> solve = run.nmpc->solve_ms;
    std::sort(solve.begin(), solve.end());
    row.cpu[v] = solve.empty() ? 0.0 : solve[solve.size() / 2] * 1e-3;
    row.mem[v] = static_cast<double>(v == 0 ? b.r_memory_bytes() : b.s_memory_bytes()) / 1e6;
    row.rules[v] = v == 0 ? b.raw_rule_count() : b.fractal_rule_count();
  }
  return row;
}

// One case of table3.json: the measured row and the paper's numbers.
nlohmann::ordered_json Table3RowJson(const Table3Case& c, const Table3Row& r) {
  return {{"case", c.label},
          {"R_rules", r.rules[0]},
          {"S_rules", r.rules[1]},
          {"R_memory_MB", r.mem[0]},
          {"S_memory_MB", r.mem[1]},
          {"R_cpu_per_move_s", r.cpu[0]},
          {"S_cpu_per_move_s", r.cpu[1]},
          {"moves_timed", r.moves_timed},
          {"identification_disturbance_values", r.disturbance_values},
          {"paper",
           {{"R_MB", c.paper[0]}, {"R_s", c.paper[1]}, {"S_MB", c.paper[2]}, {"S_s", c.paper[3]}}}};
}

// table3.csv row by row as the cases are measured; the JSON, the gnuplot data and the summary
// line at the end.
class Table3Output {
 public:
  explicit Table3Output(const ExperimentContext* ctx)
      : ctx_(ctx), csv_(absl::StrCat(ctx->out, "/table3.csv")) {
    csv_ << "case,R_rules,S_rules,R_memory_MB,S_memory_MB,R_cpu_per_move_s,S_cpu_per_move_s,"
            "paper_R_MB,paper_R_s,paper_S_MB,paper_S_s\n";
  }

  void Add(const Table3Case& c, const Table3Row& r) {
    csv_ << '"' << c.label << '"' << "," << r.rules[0] << "," << r.rules[1]
         << absl::StrFormat(",%.6g,%.6g,%.6g,%.6g,%g,%g,%g,%g\n", r.mem[0], r.mem[1], r.cpu[0],
                            r.cpu[1], c.paper[0], c.paper[1], c.paper[2], c.paper[3]);
    absl::StrAppend(&gp_data_, absl::StrFormat("%d \"%s\" %.6g %.6g %.6g %.6g\n", rows_, c.label,
                                               r.mem[0], r.mem[1], r.cpu[0], r.cpu[1]));
    cases_.push_back(Table3RowJson(c, r));
    absl::StrAppend(&line_, absl::StrFormat(" | %s: R %.3g MB %.3g s, S %.3g MB %.3g s", c.label,
                                            r.mem[0], r.cpu[0], r.mem[1], r.cpu[1]));
    ++rows_;
  }

  // Writes table3.json and table3.png; returns the summary line.
  absl::StatusOr<std::string> Finish() {
    csv_.close();
    const nlohmann::ordered_json json = {
        {"experiment", "table3"},
        {"cases", cases_},
        {"cpu", "median server solve time per OptimizeMove (SolverSummary.solve_time_us)"},
        {"memory",
         "BuildStatistics r_memory_bytes of the raw model, s_memory_bytes of the fractal model"}};
    FMPC_RETURN_IF_ERROR(WriteJsonFile(absl::StrCat(ctx_->out, "/table3.json"), json));
    FMPC_RETURN_IF_ERROR(RunGnuplot(
        *ctx_, "table3",
        absl::StrCat("set terminal pngcairo size 1000,450 font 'Sans,10'\nset output "
                     "'table3.png'\n$d << EOD\n",
                     gp_data_,
                     "EOD\nset multiplot layout 1,2 title 'Table 3: memory and CPU time per move, "
                     "R (raw) vs S (fractal)'\nset style data histogram\nset style histogram "
                     "cluster gap 1\nset style fill solid 0.7\nset logscale y\nset grid y\n"
                     "set xtics rotate by -20\nset ylabel 'memory [MB]'\n"
                     "plot $d using 3:xtic(2) title 'R', '' using 4 title 'S'\n"
                     "set ylabel 'CPU per move [s]'\n"
                     "plot $d using 5:xtic(2) title 'R', '' using 6 title 'S'\n"
                     "unset multiplot\n")));
    return line_;
  }

 private:
  const ExperimentContext* ctx_;
  std::ofstream csv_;
  nlohmann::ordered_json cases_ = nlohmann::ordered_json::array();
  std::string line_ = "table3";
  std::string gp_data_;
  int rows_ = 0;
};

absl::StatusOr<std::string> Table3(const ExperimentContext& ctx) {
  constexpr Table3Case cases[] = {
      {"SISO CSTR", "fig7", Loop::kCstr, {88, 1.1, 1.3, 0.21}},
      {"MIMO CSTR", "fig9", Loop::kJacketedCstr, {465, 0.65, 0.7, 0.01}},
      {"column SISO", "fig11", Loop::kColumnSiso, {21, 0.08, 3, 0.1}},
      {"column MIMO", "fig14", Loop::kColumnMimo, {80, 0.2, 3.1, 0.08}},
  };
  Table3Output out(&ctx);
  for (size_t i = 0; i < std::size(cases); ++i) {
    FMPC_ASSIGN_OR_RETURN(const Table3Row row,
                          MeasureTable3Case(ctx, cases[i], static_cast<int>(i)));
    out.Add(cases[i], row);
  }
  return out.Finish();
}

}  // namespace

const std::vector<ExperimentEntry>& Experiments() {
  static const std::vector<ExperimentEntry> kAll = {
      // Priority order (the headline claims first), so that a cut-short `all` has them.
      ClosedLoop({"fig7", "Fig. 7: SISO CSTR regulation, A_i 1 -> 1.05", Loop::kCstr,
                  RuleModels::kFractalAndRaw, "pid", AblationRuns::kFull}),
      {"fig5", Fig5},
      {"fig6", Fig6},
      {"table3", Table3},
      {"fig10", Fig10},
      // The column's SISO loops plot the smooth χ (docs/CONTROL.md).
      ClosedLoop({"fig11", "Fig. 11: column SISO regulation, x_F 0.3 -> 0.2", Loop::kColumnSiso,
                  RuleModels::kFractal, "pi", AblationRuns::kReduced, Estimation::kPaper,
                  ChiNeighbourhood::kSmooth}),
      ClosedLoop({"fig13",
                  "Fig. 13: column SISO, x_F 0.3 -> 0.2, set point 0.998 -> 0.9975 at 150 min",
                  Loop::kColumnSiso, RuleModels::kFractal, "physical", AblationRuns::kNone,
                  Estimation::kPaper, ChiNeighbourhood::kSmooth}),
      // The two loops with 8 % noise: the observer and a move suppression (docs/CONTROL.md).
      ClosedLoop({"fig8", "Fig. 8: SISO CSTR regulation with 8 % measurement noise", Loop::kCstr,
                  RuleModels::kFractalAndRaw, "pid", AblationRuns::kNone,
                  Estimation::kObserverAndMoveSuppression}),
      ClosedLoop({"fig9", "Fig. 9: MIMO jacketed CSTR, C_Af +5 %, 8 % noise", Loop::kJacketedCstr,
                  RuleModels::kFractal, "pid", AblationRuns::kNone,
                  Estimation::kObserverAndMoveSuppression}),
      ClosedLoop({"fig12", "Fig. 12: column SISO, x_F 0.3 -> 0.25, fractal vs raw rules",
                  Loop::kColumnSiso, RuleModels::kFractalAndRaw, "", AblationRuns::kNone,
                  Estimation::kPaper, ChiNeighbourhood::kSmooth}),
      ClosedLoop({"fig14", "Fig. 14: column MIMO, x_F 0.3 -> 0.2, 2 % noise", Loop::kColumnMimo,
                  RuleModels::kFractal, "pi", AblationRuns::kReduced}),
  };
  return kAll;
}

}  // namespace fmpc
