// Prints the accuracy table in the setting of docs/DESIGN.md §10: 10-step prediction RMSE
// (scaled, span of R [0.40, 0.56]) of every predictor variant on the SISO CSTR (Ts 15 s,
// n = m = 3), built from 2000 identification samples at A_i = 1.00 (APRBS T_i in [405, 432] K)
// and tested on a fresh APRBS run at A_i = 1.00 and at A_i = 1.05; plus |R|, |S|, D and sizes.
// Not a timed benchmark: a measurement program whose output goes into docs/MODEL.md.
//
//   fmpc_fractal_accuracy [--noise F | --id-noise F --test-noise F] [--sweep]
// Noise is Gaussian, F × span of R, on the measured outputs; errors are always taken against
// the noise-free plant.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "core/fractal/fractal_dimension.h"
#include "core/fractal/fractal_predictor.h"
#include "core/fractal/fractal_reducer.h"
#include "core/rules/raw_rule_predictor.h"
#include "core/rules/raw_rule_set.h"
#include "testing/cstr_fractal_tuning.h"
#include "testing/cstr_test_plant.h"

namespace fmpc {
namespace {

constexpr int kN = 3, kM = 3, kHorizon = 10;

struct Data {
  testing::CstrRun id;       // scaled identification run
  testing::CstrRun test[2];  // scaled test runs at A_i = 1.00, 1.05
};

Data MakeData(double id_noise, double test_noise) {
  Data d;
  testing::AprbsOptions a;
  a.seed = 1;
  d.id = testing::ScaleCstrRun(testing::SimulateCstr(testing::Aprbs(2000, a), 1.0, id_noise, 5));
  a.seed = 2;
  const std::vector<double> u = testing::Aprbs(600, a);
  d.test[0] = testing::ScaleCstrRun(testing::SimulateCstr(u, 1.00, test_noise, 6));
  d.test[1] = testing::ScaleCstrRun(testing::SimulateCstr(u, 1.05, test_noise, 6));
  return d;
}

// Multi-step predictor in scaled units: (y_hist ny×(n+1), u_hist nu×m, plan nu×N) → out.
using Sim = std::function<void(const double*, const double*, const double*, int, double*)>;

// RMSE of the 10-step-ahead prediction (ŷ_{k+10} − y_{k+10}) over every window of the run,
// against the noise-free truth when the run is noisy (the same run simulated without noise).
double Rmse(const Sim& sim, const testing::CstrRun& run, const testing::CstrRun& truth) {
  double se = 0.0;
  int count = 0;
  for (int k = kN; k + kHorizon < run.y.rows(); ++k) {
    double yh[kN + 1], uh[kM], plan[kHorizon], out[kHorizon];
    for (int j = 0; j <= kN; ++j) yh[j] = run.y(k - kN + j, 0);
    for (int j = 0; j < kM; ++j) uh[j] = run.u(k - kM + j, 0);
    for (int j = 0; j < kHorizon; ++j) plan[j] = run.u(k + j, 0);
    sim(yh, uh, plan, kHorizon, out);
    const double e = out[kHorizon - 1] - truth.y(k + kHorizon, 0);
    se += e * e;
    ++count;
  }
  return std::sqrt(se / count);
}

struct Row {
  std::string name;
  double rmse[2];
  long long size;
  long long bytes;
};

// The table row of predictor `sim`: its RMSE on both test runs.
Row Evaluate(std::string name, const Sim& sim, const Data& data, const Data& clean, long long size,
             long long bytes) {
  return {std::move(name),
          {Rmse(sim, data.test[0], clean.test[0]), Rmse(sim, data.test[1], clean.test[1])},
          size,
          bytes};
}

struct Flags {
  double noise = 0.0;  // the larger of the two below
  double id_noise = 0.0;
  double test_noise = 0.0;
  bool sweep = false;
};

Flags ParseFlags(int argc, char** argv) {
  double noise = 0.0, id_noise = -1.0, test_noise = -1.0;
  Flags f;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--noise") == 0 && i + 1 < argc) noise = std::atof(argv[++i]);
    if (std::strcmp(argv[i], "--id-noise") == 0 && i + 1 < argc) id_noise = std::atof(argv[++i]);
    if (std::strcmp(argv[i], "--test-noise") == 0 && i + 1 < argc)
      test_noise = std::atof(argv[++i]);
    if (std::strcmp(argv[i], "--sweep") == 0) f.sweep = true;
  }
  f.id_noise = id_noise < 0.0 ? noise : id_noise;
  f.test_noise = test_noise < 0.0 ? noise : test_noise;
  f.noise = std::max(f.id_noise, f.test_noise);
  return f;
}

// R1 of the identification run.
absl::StatusOr<RawRuleSet> BuildR1(const Data& data) {
  ModelSpec spec;
  spec.output_tags = {"R"};
  spec.input_tags = {"Ti"};
  spec.output_ranges = {
      EngineeringRange{testing::CstrTestPlant::kRLo, testing::CstrTestPlant::kRHi}};
  spec.input_ranges = {
      EngineeringRange{testing::CstrTestPlant::kTiLo, testing::CstrTestPlant::kTiHi}};
  spec.ts_us = 15'000'000;
  spec.output_order = kN;
  spec.input_order = kM;
  Eigen::MatrixXd seg(data.id.y.rows(), 2);
  seg << data.id.y, data.id.u;
  return RawRuleSet::BuildFromScaled(spec, std::span<const Eigen::MatrixXd>(&seg, 1));
}

// The outputs R2 is extracted from: as measured, or zero-phase smoothed (FMPC_SMOOTH =
// half-width of a centred moving average, an experiment for noisy data).
Eigen::MatrixXd R2Outputs(const Data& data) {
  Eigen::MatrixXd ys = data.id.y;
  if (const char* hw = std::getenv("FMPC_SMOOTH"); hw != nullptr) {
    const int w = std::atoi(hw);
    for (Eigen::Index k = 0; k < ys.rows(); ++k) {
      const Eigen::Index a = std::max<Eigen::Index>(0, k - w),
                         b = std::min<Eigen::Index>(ys.rows() - 1, k + w);
      ys(k, 0) = data.id.y.middleRows(a, b - a + 1).mean();
    }
  }
  return ys;
}

struct Variant {
  std::string name;
  FractalOptions fo;
  ChiOptions co;
};

FractalOptions FractalOptionsOf(SimilarityMode mode, double eps, double band) {
  FractalOptions f;
  f.mode = mode;
  f.epsilon = eps;
  f.eta = 1e-4;
  f.context_band = band;
  return f;
}

// The variant the hybrid blends with R1.
constexpr char kBest[] = "S joint, local_linear, filtered context";

ChiOptions LocalLinear() {
  ChiOptions ll;
  ll.variant = ChiVariant::kLocalLinear;
  return ll;
}

ChiOptions ScheduledLinear() {
  ChiOptions sch;
  sch.variant = ChiVariant::kScheduledLinear;
  sch.context_width = 0.15;
  sch.context_filter = 0.85;
  return sch;
}

// A grid of χ variants on joint-mode S: every combination of the listed values, ε outermost,
// then band, context width, neighbours, context filter and ridge (the order of the rows).
struct Sweep {
  ChiOptions base;
  std::vector<double> eps, band, width;
  std::vector<int> neighbors;
  std::vector<double> filter, ridge;
  // The variant's name from its values (eps, band, width, neighbors, filter, ridge).
  std::string (*name)(double, double, double, int, double, double);
};

void AddSweep(const Sweep& s, std::vector<Variant>* variants) {
  for (double eps : s.eps) {
    for (double band : s.band) {
      for (double w : s.width) {
        for (int nb : s.neighbors) {
          for (double lambda : s.filter) {
            for (double ridge : s.ridge) {
              ChiOptions c = s.base;
              c.context_width = w;
              c.neighbors = nb;
              c.context_filter = lambda;
              c.ridge = ridge;
              variants->push_back({s.name(eps, band, w, nb, lambda, ridge),
                                   FractalOptionsOf(SimilarityMode::kJoint, eps, band), c});
            }
          }
        }
      }
    }
  }
}

// FMPC_SCHED: scheduled_linear over ε, context width, filter and ridge.
void AddScheduledSweep(std::vector<Variant>* variants) {
  const ChiOptions sch = ScheduledLinear();
  AddSweep({sch,
            {0.02, 0.05, 0.1},
            {0.0},
            {0.05, 0.1, 0.15, 0.2, 0.3},
            {sch.neighbors},
            {0.7, 0.78, 0.85, 0.9},
            {1e-3, 1e-2},
            [](double eps, double, double w, int, double lambda, double ridge) {
              char name[128];
              std::snprintf(name, sizeof(name), "sched eps %.2f w %.2f lambda %.2f ridge %g", eps,
                            w, lambda, ridge);
              return std::string(name);
            }},
           variants);
}

// FMPC_DIAG: local_linear over ε, context width, neighbours and filter.
void AddDiagnosticSweep(std::vector<Variant>* variants) {
  const ChiOptions ll = LocalLinear();
  AddSweep({ll,
            {1e-4, 0.02},
            {0.0},
            {0.05, 0.1, 0.2},
            {16, 60, 400},
            {0.0, 0.5, 0.78, 0.9, 1.0},
            {ll.ridge},
            [](double eps, double, double w, int nb, double lambda, double) {
              char name[128];
              std::snprintf(name, sizeof(name), "diag eps %.4f w %.2f K %d lambda %g", eps, w, nb,
                            lambda);
              return std::string(name);
            }},
           variants);
}

// --sweep: local_linear over ε, context band and width, neighbours and ridge.
void AddLocalLinearSweep(std::vector<Variant>* variants) {
  const ChiOptions ll = LocalLinear();
  AddSweep({ll,
            {0.02, 0.05, 0.1},
            {0.0, 0.1},
            {0.0, 0.05, 0.1, 0.2},
            {16, 28, 60, 150},
            {ll.context_filter},
            {1e-3, 1e-1},
            [](double eps, double band, double w, int nb, double, double ridge) {
              char name[128];
              std::snprintf(name, sizeof(name), "ll eps %.2f band %.2f w %.2f K %d ridge %g", eps,
                            band, w, nb, ridge);
              return std::string(name);
            }},
           variants);
}

void AddTableVariants(double noise, std::vector<Variant>* variants) {
  ChiOptions avg, llc = LocalLinear(), avgc, avgf;
  llc.context_width = 0.1;  // kernel on u_k alone
  avgc.context_width = 0.1;
  avgf = avgc;
  avgf.context_filter = 0.78;
  const ChiOptions ll = LocalLinear(), llf = testing::CstrChiOptions(), sch = ScheduledLinear();
  const SimilarityMode joint = SimilarityMode::kJoint;
  const FractalOptions outputs = FractalOptionsOf(SimilarityMode::kOutputs, 0.05, 0);
  const FractalOptions fo = FractalOptionsOf(joint, 0.05, 0);
  variants->push_back({"S outputs (paper), average", outputs, avg});
  variants->push_back({"S outputs (paper), local_linear", outputs, ll});
  variants->push_back({"S joint, average", fo, avg});
  variants->push_back({"S joint, local_linear", fo, ll});
  variants->push_back({"S joint, average, context u_k", fo, avgc});
  variants->push_back({"S joint, local_linear, context u_k", fo, llc});
  variants->push_back({"S joint, average, filtered context", fo, avgf});
  variants->push_back({kBest, fo, llf});
  variants->push_back(
      {"S joint eps 0.02, local_linear, filtered context", FractalOptionsOf(joint, 0.02, 0), llf});
  variants->push_back({"S joint eps 0.05 band 0.1, local_linear, filtered context",
                       FractalOptionsOf(joint, 0.05, 0.1), llf});
  variants->push_back({"S joint, scheduled_linear, filtered context", fo, sch});
  variants->push_back({"S joint eps 0.02, scheduled_linear, filtered context",
                       FractalOptionsOf(joint, 0.02, 0), sch});
  variants->push_back({"S joint eps 0.1, scheduled_linear, filtered context",
                       FractalOptionsOf(joint, 0.1, 0), sch});
  if (std::getenv("FMPC_SCHED") != nullptr) AddScheduledSweep(variants);
  if (noise > 0.0) {
    // Noise-aware fits: σ of an increment = √2 × the output noise.
    ChiOptions schn = sch, llfn = llf;
    schn.increment_noise = llfn.increment_noise = std::sqrt(2.0) * noise;
    variants->push_back({"S joint, scheduled_linear, filtered context, noise-aware", fo, schn});
    variants->push_back({"S joint, local_linear, filtered context, noise-aware", fo, llfn});
  }
}

// Every variant of the run: the table's, then the sweeps the flags and environment ask for.
std::vector<Variant> Variants(const Flags& flags) {
  std::vector<Variant> variants;
  AddTableVariants(flags.noise, &variants);
  if (std::getenv("FMPC_DIAG") != nullptr) AddDiagnosticSweep(&variants);
  if (flags.sweep) AddLocalLinearSweep(&variants);
  return variants;
}

// Reduces R2 and builds χ for every variant, appending its row; `chis` keeps the predictors
// (reserved, so that `best`, pointing into it, stays valid). False, after saying why on
// stderr where there is something to say, when a variant fails.
bool AddVariantRows(const IncrementalRules& rules, const std::vector<Variant>& variants,
                    const Data& data, const Data& clean, std::vector<FractalChi>* chis,
                    std::vector<Row>* rows, const FractalChi** best) {
  chis->reserve(variants.size());
  for (const Variant& v : variants) {
    ReductionSummary summary;
    auto s = ReduceRules(rules, v.fo, &summary);
    if (!s.ok()) return false;
    auto chi = FractalChi::Create(*s, v.co);
    if (!chi.ok()) {
      std::fprintf(stderr, "%s: %s\n", v.name.c_str(), std::string(chi.status().message()).c_str());
      return false;
    }
    chis->push_back(std::move(*chi));
    const FractalChi& c = chis->back();
    const Sim sim = [&](const double* yh, const double* uh, const double* plan, int steps,
                        double* out) { c.Predict(yh, uh, plan, steps, out, nullptr); };
    rows->push_back(Evaluate(v.name, sim, data, clean, s->size(), s->bytes()));
    if (v.name == kBest) *best = &c;
  }
  return true;
}

// Hybrid: blend R1 and the best fractal variant per step by R1's coverage.
Row HybridRow(const RawRuleSet& r1, std::vector<FuzzyStepInfo>& r1_info, const FractalChi& best,
              const Data& data, const Data& clean) {
  const Sim hybrid = [&](const double* yh, const double* uh, const double* plan, int steps,
                         double* out) {
    std::vector<double> o1(static_cast<size_t>(steps)), o2(static_cast<size_t>(steps));
    SimulateRawRules(r1, yh, uh, plan, steps, o1.data(), r1_info.data());
    best.Predict(yh, uh, plan, steps, o2.data(), nullptr);
    for (int i = 0; i < steps; ++i) {
      const double w = r1_info[static_cast<size_t>(i)].coverage;
      out[i] = w * o1[static_cast<size_t>(i)] + (1.0 - w) * o2[static_cast<size_t>(i)];
    }
  };
  return Evaluate("hybrid: R1 and S (joint, local_linear, filtered context) by R1 coverage", hybrid,
                  data, clean, r1.size() + best.set().size(), 0);
}

void PrintReport(const Data& data, double noise, const IncrementalRules& rules,
                 const std::vector<Row>& rows) {
  std::printf(
      "SISO CSTR, Ts 15 s, n = m = 3, %ld identification samples (APRBS seed 1, T_i in "
      "[405, 432] K, A_i = 1.00), test: APRBS seed 2, 600 samples; noise %.3f of span\n",
      static_cast<long>(data.id.y.rows()), noise);
  std::printf("|R| (R2 rules) = %d\n", rules.size());
  {
    auto s = ReduceRules(rules, FractalOptionsOf(SimilarityMode::kJoint, 0.05, 0));
    auto so = ReduceRules(rules, FractalOptionsOf(SimilarityMode::kOutputs, 0.05, 0));
    const FractalDimensionReport dj = ComputeFractalDimension(*s),
                                 dout = ComputeFractalDimension(*so);
    std::printf("D (joint, eps 0.05) = %.4f over %lld removals; D (outputs) = %.4f, %d groups\n",
                dj.overall.dimension, static_cast<long long>(dj.overall.removed),
                dout.overall.dimension, so->group_count());
  }
  std::printf("| predictor, 10-step RMSE (scaled) | A_i = 1.00 | A_i = 1.05 | rules | bytes |\n");
  std::printf("|---|---|---|---|---|\n");
  for (const Row& r : rows) {
    std::printf("| %s | %.4f | %.4f | %lld | %lld |\n", r.name.c_str(), r.rmse[0], r.rmse[1],
                r.size, r.bytes);
  }
}

int Main(int argc, char** argv) {
  const Flags flags = ParseFlags(argc, argv);
  const Data data = MakeData(flags.id_noise, flags.test_noise);
  const Data clean = flags.noise > 0.0 ? MakeData(0.0, 0.0) : data;
  auto r1 = BuildR1(data);
  if (!r1.ok()) {
    std::fprintf(stderr, "R1: %s\n", std::string(r1.status().message()).c_str());
    return 1;
  }
  std::vector<FuzzyStepInfo> r1_info(kHorizon);
  const Sim r1_sim = [&](const double* yh, const double* uh, const double* plan, int steps,
                         double* out) {
    SimulateRawRules(*r1, yh, uh, plan, steps, out, r1_info.data());
  };
  auto rules =
      ExtractIncrementalRules({ScaledSegment{R2Outputs(data), data.id.u}}, IncrementalLayout{});
  if (!rules.ok()) return 1;

  std::vector<Row> rows;
  rows.push_back(Evaluate("raw R1, fuzzy eq. 8-9", r1_sim, data, clean, r1->size(),
                          static_cast<long long>(r1->MemoryBytes())));
  std::vector<FractalChi> chis;
  const FractalChi* best = nullptr;
  if (!AddVariantRows(*rules, Variants(flags), data, clean, &chis, &rows, &best)) return 1;
  if (best != nullptr) rows.push_back(HybridRow(*r1, r1_info, *best, data, clean));
  PrintReport(data, flags.noise, *rules, rows);
  return 0;
}

}  // namespace
}  // namespace fmpc

int main(int argc, char** argv) { return fmpc::Main(argc, argv); }
