// The validation table of docs/MODEL.md: for each of the paper's plants and the heater, a model
// identified on one APRBS run at the design disturbance and scored on fresh APRBS runs (another
// seed) at the design and at an off-design disturbance — one-step, 10-step and free-run RMSE,
// worst output in % of span — for the least-squares ARX, the raw rules R1, the paper's χ{S}
// (average), the local-linear χ{S} (the server's default predictor), the scheduled-linear χ{S}
// and the local model network. Every model comes out of the one pipeline (core/model) with the
// server's defaults: n = m = 3, τ joint, ε 0.05, η 1e-4, nothing held out.
//
//   fmpc_model_validation            prints the Markdown table to stdout, build times to stderr
//   fmpc_model_validation --sweep    the local model network's options at fixed structure
#include <time.h>

#include <cstdio>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "core/model/local_model_network.h"
#include "core/model/model_pipeline.h"
#include "core/model/orders.h"
#include "core/model/validation.h"
#include "plants/closed_loop.h"
#include "plants/identification.h"
#include "plants/plant_registry.h"
#include "plants/scenario.h"

namespace fmpc {
namespace {

struct PlantCase {
  std::string scenario;  // identification scenario (plants/scenario.cc)
  double design = 0.0;   // disturbance of the identification run
  double off_design = 0.0;
  const char* disturbance = "";
};

// One APRBS run at disturbance `d` with excitation seed `seed` (for the CSTR, the Fig. 7
// identification design).
absl::StatusOr<AlignedSegment> Run(const PlantCase& p, double d, uint64_t seed) {
  FMPC_ASSIGN_OR_RETURN(Scenario s, FindScenario(p.scenario));
  if (p.scenario == "ident_cstr" && s.excitation.has_value()) {
    s.initial_input = Eigen::VectorXd::Constant(1, 420.0);
    s.excitation->amplitude = Eigen::VectorXd::Constant(1, 15.0);
    s.excitation->segment_duration = 4000 * s.sample_period;
    s.duration = s.excitation->segment_duration;
  }
  return IdentificationSegment(std::move(s), d, seed);
}

absl::StatusOr<ModelDefinition> Definition(const PlantCase& p) {
  FMPC_ASSIGN_OR_RETURN(Scenario s, FindScenario(p.scenario));
  ModelDefinition d;
  FMPC_ASSIGN_OR_RETURN(d.spec, PlantModelSpec(s, 3, 3));
  d.max_hold_us = 3 * d.spec.ts_us;
  d.eta_from_noise = true;  // the server's default η
  d.validation.holdout_fraction = 0.0;
  return d;
}

double CpuSeconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

std::string Pct(double v) {
  if (std::isnan(v)) return "-";
  if (std::isinf(v)) return "diverged";
  return absl::StrFormat("%.3g", v);
}

// The local model network's options swept on one plant: centres × anchor × ridge (fixed
// structure), each fitted on the identification run and scored on the fresh runs at the design
// and off it (columns: 1-step, 10-step, free run, then the same off design).
absl::Status Sweep(const PlantCase& p) {
  FMPC_ASSIGN_OR_RETURN(ModelDefinition d, Definition(p));
  FMPC_ASSIGN_OR_RETURN(AlignedSegment ident, Run(p, p.design, 1));
  FMPC_ASSIGN_OR_RETURN(AlignedSegment on, Run(p, p.design, 101));
  FMPC_ASSIGN_OR_RETURN(AlignedSegment off, Run(p, p.off_design, 101));
  for (int centers : {1, 4, 8, 16}) {
    for (double anchor : {0.0, 0.3, 1.0}) {
      for (double ridge : {1e-4, 1e-1}) {
        LocalModelNetworkOptions o;
        o.centers = centers;
        o.anchor = anchor;
        o.ridge = ridge;
        o.choose_structure = false;
        o.max_horizon = 100000;
        FMPC_ASSIGN_OR_RETURN(LocalModelNetwork lmn,
                              LocalModelNetwork::Fit(d.spec, {&ident, 1}, o));
        const PredictorScore a = ScorePredictor(lmn, {&on, 1}, d.spec, d.validation);
        const PredictorScore b = ScorePredictor(lmn, {&off, 1}, d.spec, d.validation);
        std::printf("| %s | C %d λ %g ridge %g | %s | %s | %s | %s | %s | %s |\n",
                    p.scenario.c_str(), centers, anchor, ridge, Pct(a.worst_pct.one_step).c_str(),
                    Pct(a.worst_pct.horizon).c_str(), Pct(a.worst_pct.free_run).c_str(),
                    Pct(b.worst_pct.one_step).c_str(), Pct(b.worst_pct.horizon).c_str(),
                    Pct(b.worst_pct.free_run).c_str());
      }
    }
  }
  return absl::OkStatus();
}

// The orders ChooseOrders picks from the identification run (what a model created without
// orders gets): each input's dead time, then every candidate ARX(n, m) with its held-out scores.
absl::Status Orders(const PlantCase& p) {
  FMPC_ASSIGN_OR_RETURN(ModelDefinition d, Definition(p));
  FMPC_ASSIGN_OR_RETURN(AlignedSegment ident, Run(p, p.design, 1));
  const double c0 = CpuSeconds();
  FMPC_ASSIGN_OR_RETURN(OrdersChoice choice, ChooseOrders(d.spec, {&ident, 1}));
  std::string delays;
  for (size_t j = 0; j < choice.input_delay.size(); ++j) {
    absl::StrAppend(&delays, j == 0 ? "" : ", ", d.spec.input_tags[j], " ", choice.input_delay[j]);
  }
  std::printf("| %s | dead time (samples): %s; chosen n %d, m %d; %.2f s CPU | | |\n",
              p.scenario.c_str(), delays.c_str(), choice.output_order, choice.input_order,
              CpuSeconds() - c0);
  for (const OrdersCandidate& c : choice.candidates) {
    std::printf("| | ARX(%d, %d) | %s | %s |\n", c.output_order, c.input_order,
                Pct(c.horizon_pct).c_str(), Pct(c.free_run_pct).c_str());
  }
  return absl::OkStatus();
}

// The fixed bandwidth of the smooth χ the column's closed-loop figures use.
constexpr double kSmoothBandwidth = 0.5;

absl::Status Table(const PlantCase& p) {
  FMPC_ASSIGN_OR_RETURN(ModelDefinition d, Definition(p));
  FMPC_ASSIGN_OR_RETURN(AlignedSegment ident, Run(p, p.design, 1));
  // What validation adds to a rebuild: the same build with the server's default hold-out (the
  // fit on 80 %, the ARX, three predictors scored) against none, CPU time of this thread.
  ModelDefinition held = d;
  held.validation.holdout_fraction = 0.2;
  held.predictor = PredictorKind::kAuto;
  const double c0 = CpuSeconds();
  FMPC_ASSIGN_OR_RETURN(BuiltModel auto_built, BuildModelFromSegments(held, {ident}));
  const double c1 = CpuSeconds();
  FMPC_ASSIGN_OR_RETURN(BuiltModel built, BuildModelFromSegments(d, {ident}));
  const double c2 = CpuSeconds();
  std::fprintf(stderr, "%s: build %.3f s CPU with the 0.2 hold-out scored, %.3f s without\n",
               p.scenario.c_str(), c1 - c0, c2 - c1);
  std::printf("| %s | R1: %lld rules, S: %lld, network: %d centres, λ %g | | | | |\n",
              p.scenario.c_str(), static_cast<long long>(built.statistics.raw_rule_count),
              static_cast<long long>(built.statistics.fractal_rule_count),
              built.statistics.network_centers, built.statistics.network_anchor);
  for (double dist : {p.design, p.off_design}) {
    FMPC_ASSIGN_OR_RETURN(AlignedSegment fresh, Run(p, dist, 101));
    for (PredictorKind kind : {PredictorKind::kArx, PredictorKind::kRaw, PredictorKind::kAverage,
                               PredictorKind::kLocalLinear, PredictorKind::kScheduledLinear,
                               PredictorKind::kLocalModelNetwork}) {
      ModelDefinition served = d;
      served.predictor = kind;
      // The server's default context for the scheduled fit.
      if (kind == PredictorKind::kScheduledLinear) served.chi.context_width = 0.1;
      FMPC_ASSIGN_OR_RETURN(std::shared_ptr<const Predictor> predictor,
                            MakePredictor(served, built.encodings));
      const PredictorScore s = ScorePredictor(*predictor, {&fresh, 1}, d.spec, d.validation);
      std::printf("| | %s = %g | %s | %s | %s | %s |\n", p.disturbance, dist,
                  PredictorKindName(kind), Pct(s.worst_pct.one_step).c_str(),
                  Pct(s.worst_pct.horizon).c_str(), Pct(s.worst_pct.free_run).c_str());
    }
    // The smooth local-linear χ (a fixed bandwidth, the column loops' spec).
    ModelDefinition smooth = d;
    smooth.predictor = PredictorKind::kLocalLinear;
    smooth.chi.neighbors = 0;
    smooth.chi.bandwidth = kSmoothBandwidth;
    FMPC_ASSIGN_OR_RETURN(std::shared_ptr<const Predictor> smooth_predictor,
                          MakePredictor(smooth, built.encodings));
    const PredictorScore ss = ScorePredictor(*smooth_predictor, {&fresh, 1}, d.spec, d.validation);
    std::printf("| | %s = %g | local_linear, bandwidth %g | %s | %s | %s |\n", p.disturbance, dist,
                kSmoothBandwidth, Pct(ss.worst_pct.one_step).c_str(),
                Pct(ss.worst_pct.horizon).c_str(), Pct(ss.worst_pct.free_run).c_str());
    // The server's default: the kind the build's own hold-out chose, fitted on 80 % of the run.
    FMPC_ASSIGN_OR_RETURN(std::shared_ptr<const Predictor> chosen,
                          MakePredictor(held, auto_built.encodings));
    const PredictorScore s = ScorePredictor(*chosen, {&fresh, 1}, d.spec, d.validation);
    std::printf("| | %s = %g | auto (%s) | %s | %s | %s |\n", p.disturbance, dist,
                PredictorKindName(auto_built.encodings.served), Pct(s.worst_pct.one_step).c_str(),
                Pct(s.worst_pct.horizon).c_str(), Pct(s.worst_pct.free_run).c_str());
  }
  return absl::OkStatus();
}

}  // namespace
}  // namespace fmpc

int main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (mode == "--orders") {
    std::printf("| plant | candidate | 10-step %% | free run %% |\n|---|---|---|---|\n");
  } else {
    std::printf("| plant | validation run | predictor | 1-step %% | 10-step %% | free run %% |\n");
    std::printf("|---|---|---|---|---|---|\n");
  }
  const std::vector<fmpc::PlantCase> cases = {
      {"ident_cstr", 1.0, 1.05, "A_i"},
      {"ident_jacketed_cstr", 1.0, 1.05, "C_Af"},
      {"ident_column", 0.3, 0.25, "x_F"},
      {"ident_heater", 20.0, 25.0, "T_amb"},
      {"ident_wiener_hammerstein", 0.0, 1.0, "d"},
  };
  for (const fmpc::PlantCase& p : cases) {
    const absl::Status s = mode == "--sweep"    ? fmpc::Sweep(p)
                           : mode == "--orders" ? fmpc::Orders(p)
                                                : fmpc::Table(p);
    if (!s.ok()) {
      std::fprintf(stderr, "%s: %s\n", p.scenario.c_str(), std::string(s.message()).c_str());
      return 1;
    }
  }
  return 0;
}
