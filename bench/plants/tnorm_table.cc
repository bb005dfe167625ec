// The t-norm measurement of docs/DESIGN.md §6 on the Fig. 7 closed loop (docs/NMPC.md
// "t-norms, measured"): min (the paper's eq. 8), product and soft-min (κ = 20) in the rule
// membership of raw R1, and of R1 inside the hybrid R1/S predictor (the only place S's
// predictions depend on a t-norm: χ{S} itself combines no per-element memberships, see below).
// Rules from the Fig. 7 test's identification (bench/plants/nmpc_workloads.h). Each row is one
// whole closed-loop run: IAE, Ipopt iterations per move, CPU time per move (p50 / p99 / mean of
// NmpcController::Move, the thread's CPU clock), wall p50, and fallbacks (moves not answered by
// the full solve). The time budget is raised to 60 s so that solves end on Ipopt's criteria, not
// on a wall clock stretched by other jobs on the machine.
//
// R1 rows use the test's R1 tuning (N0 = 10, Nc = 3, R = 1e-7, eq. 7 bias) with the
// data-derived β, and again with β = 0.05 (wider trapezoids, so that several rules overlap and
// the t-norm's smoothness can matter). The fractal S row (no t-norm) is the reference.
//
//   fmpc_tnorm_table [FILTER]   (prints a Markdown table; exit 1 if a run fails or a move
//                                had to be clamped; FILTER keeps only the rows whose
//                                "<predictor> / <t-norm>" contains it, e.g. "hybrid R1/S / soft")
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "absl/strings/str_format.h"
#include "bench/plants/nmpc_workloads.h"
#include "core/fractal/hybrid_predictor.h"
#include "testing/cstr_fractal_tuning.h"

namespace fmpc {
namespace {

const char* Name(TNorm t) {
  switch (t) {
    case TNorm::kMin:
      return "min (paper)";
    case TNorm::kProduct:
      return "product";
    case TNorm::kSoftMin:
      return "soft-min κ=20";
  }
  return "?";
}

// Rows run only if "<predictor> / <t-norm>" contains this (the program's optional argument).
std::string g_filter;

bool Row(const std::string& predictor, const std::string& t_norm, Predictor* p,
         NmpcControllerOptions options, const Scenario& fig7) {
  if ((predictor + " / " + t_norm).find(g_filter) == std::string::npos) return true;
  // Solves end on Ipopt's own criteria, not on a wall clock that other jobs on the machine
  // stretch (the tests' 2 s budget was hit under load and changed the answers).
  options.nmpc.time_budget_s = 60.0;
  absl::StatusOr<RecordedLoop> loop = RecordClosedLoop(fig7, p, std::move(options));
  if (!loop.ok()) {
    std::fprintf(stderr, "%s / %s: %s\n", predictor.c_str(), t_norm.c_str(),
                 std::string(loop.status().message()).c_str());
    return false;
  }
  // Every applied input must respect the plant's constraints (the runner clamps, and counts).
  if (loop->result.inputs.at(0).clamped_samples != 0) {
    std::fprintf(stderr, "%s / %s: %d moves clamped by the runner\n", predictor.c_str(),
                 t_norm.c_str(), loop->result.inputs.at(0).clamped_samples);
    return false;
  }
  const NmpcControllerStats& s = loop->stats;
  double sum = 0.0;
  for (double t : loop->move_cpu_us) sum += t;
  const double moves = s.moves > 0 ? s.moves : 1;
  std::printf("| %s | %s | %.4f | %.1f | %.2f | %.2f | %.2f | %.2f | %d | %.1f |\n",
              predictor.c_str(), t_norm.c_str(), loop->result.outputs.at(0).iae,
              s.solver_iterations / moves, Percentile(loop->move_cpu_us, 0.5) / 1e3,
              Percentile(loop->move_cpu_us, 0.99) / 1e3, sum / moves / 1e3,
              Percentile(loop->move_us, 0.5) / 1e3, s.moves - s.rung_count[0],
              loop->result.inputs.at(0).travel);
  std::fflush(stdout);
  return true;
}

int Main(int argc, char** argv) {
  if (argc > 1) g_filter = argv[1];
  absl::StatusOr<Scenario> fig7 = FindScenario("fig7");
  absl::StatusOr<IdentifiedData> data = IdentifyCstr(4000);
  if (!fig7.ok() || !data.ok()) {
    std::fprintf(stderr, "setup failed\n");
    return 1;
  }
  absl::StatusOr<FractalBuild> s =
      BuildFractal(*data, testing::CstrReduceOptions(), testing::CstrChiOptions());
  if (!s.ok()) {
    std::fprintf(stderr, "S: %s\n", std::string(s.status().message()).c_str());
    return 1;
  }
  std::shared_ptr<FractalRulePredictor> fractal(std::move(s->predictor));
  std::printf("Fig. 7 closed loop (SISO CSTR, 100 samples), |R| = %d, |S| = %d\n\n", s->rules,
              s->representatives);
  std::printf(
      "| predictor | t-norm | IAE | Ipopt it./move | CPU p50 ms/move | CPU p99 ms/move | "
      "CPU mean ms/move | wall p50 ms/move | fallbacks | T_i travel K |\n"
      "|---|---|---|---|---|---|---|---|---|---|\n");
  bool ok = Row(absl::StrFormat("fractal S (%d)", s->representatives), "none (χ)", fractal.get(),
                CstrFractalController(), *fig7);
  for (double beta : {0.0, 0.05}) {
    for (TNorm t : {TNorm::kMin, TNorm::kProduct, TNorm::kSoftMin}) {
      absl::StatusOr<std::unique_ptr<RawRulePredictor>> r1 = BuildRaw(*data, t, beta);
      if (!r1.ok()) {
        std::fprintf(stderr, "R1: %s\n", std::string(r1.status().message()).c_str());
        return 1;
      }
      const std::string label = beta > 0.0 ? absl::StrFormat("raw R1, β = %.2g", beta)
                                           : absl::StrFormat("raw R1, β = %.2g (data)",
                                                             (*r1)->rules().params().beta.at(0));
      ok = Row(label, Name(t), r1->get(), CstrRawController(), *fig7) && ok;
    }
  }
  for (TNorm t : {TNorm::kMin, TNorm::kProduct, TNorm::kSoftMin}) {
    absl::StatusOr<std::unique_ptr<RawRulePredictor>> r1 = BuildRaw(*data, t);
    if (!r1.ok()) return 1;
    std::shared_ptr<const Predictor> raw(std::move(*r1));
    absl::StatusOr<std::unique_ptr<HybridRulePredictor>> h =
        HybridRulePredictor::Create(raw, fractal);
    if (!h.ok()) {
      std::fprintf(stderr, "hybrid: %s\n", std::string(h.status().message()).c_str());
      return 1;
    }
    ok = Row("hybrid R1/S", Name(t), h->get(), CstrFractalController(), *fig7) && ok;
  }
  return ok ? 0 : 1;
}

}  // namespace
}  // namespace fmpc

int main(int argc, char** argv) { return fmpc::Main(argc, argv); }
