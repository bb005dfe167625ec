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
#include <vector>

#include "core/fractal/fractal_dimension.h"
#include "core/fractal/fractal_predictor.h"
#include "core/fractal/fractal_reducer.h"
#include "core/rules/raw_rule_predictor.h"
#include "core/rules/raw_rule_set.h"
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

int Main(int argc, char** argv) {
  double noise = 0.0, id_noise = -1.0, test_noise = -1.0;
  bool sweep = false;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--noise") == 0 && i + 1 < argc) noise = std::atof(argv[++i]);
    if (std::strcmp(argv[i], "--id-noise") == 0 && i + 1 < argc) id_noise = std::atof(argv[++i]);
    if (std::strcmp(argv[i], "--test-noise") == 0 && i + 1 < argc)
      test_noise = std::atof(argv[++i]);
    if (std::strcmp(argv[i], "--sweep") == 0) sweep = true;
  }
  if (id_noise < 0.0) id_noise = noise;
  if (test_noise < 0.0) test_noise = noise;
  noise = std::max(id_noise, test_noise);
  const Data data = MakeData(id_noise, test_noise);
  const Data clean = noise > 0.0 ? MakeData(0.0, 0.0) : data;

  // R1.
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
  auto r1 = RawRuleSet::BuildFromScaled(spec, std::span<const Eigen::MatrixXd>(&seg, 1));
  if (!r1.ok()) {
    std::fprintf(stderr, "R1: %s\n", std::string(r1.status().message()).c_str());
    return 1;
  }
  std::vector<FuzzyStepInfo> r1_info(kHorizon);
  const Sim r1_sim = [&](const double* yh, const double* uh, const double* plan, int steps,
                         double* out) {
    SimulateRawRules(*r1, yh, uh, plan, steps, out, r1_info.data());
  };

  // R2 (optionally from zero-phase smoothed outputs: FMPC_SMOOTH = half-width of a centred
  // moving average, an experiment for noisy data).
  Eigen::MatrixXd ys = data.id.y;
  if (const char* hw = std::getenv("FMPC_SMOOTH"); hw != nullptr) {
    const int w = std::atoi(hw);
    for (Eigen::Index k = 0; k < ys.rows(); ++k) {
      const Eigen::Index a = std::max<Eigen::Index>(0, k - w),
                         b = std::min<Eigen::Index>(ys.rows() - 1, k + w);
      ys(k, 0) = data.id.y.middleRows(a, b - a + 1).mean();
    }
  }
  auto rules = ExtractIncrementalRules({ScaledSegment{ys, data.id.u}}, IncrementalLayout{});
  if (!rules.ok()) return 1;

  std::vector<Row> rows;
  rows.push_back(
      {"raw R1, fuzzy eq. 8-9",
       {Rmse(r1_sim, data.test[0], clean.test[0]), Rmse(r1_sim, data.test[1], clean.test[1])},
       r1->size(),
       static_cast<long long>(r1->MemoryBytes())});

  struct Variant {
    std::string name;
    FractalOptions fo;
    ChiOptions co;
  };
  std::vector<Variant> variants;
  auto fo_of = [](SimilarityMode mode, double eps, double band) {
    FractalOptions f;
    f.mode = mode;
    f.epsilon = eps;
    f.eta = 1e-4;
    f.context_band = band;
    return f;
  };
  ChiOptions avg, ll, llc, avgc, llf, avgf;
  ll.variant = ChiVariant::kLocalLinear;
  llc = ll;
  llc.context_width = 0.1;  // kernel on u_k alone
  avgc.context_width = 0.1;
  llf = llc;
  llf.context_filter = 0.78;  // ū_k: e^{−Ts/τ}, the residence-time pole (15 s / 60 s)
  llf.neighbors = 16;
  avgf = avgc;
  avgf.context_filter = 0.78;
  const SimilarityMode joint = SimilarityMode::kJoint;
  variants.push_back({"S outputs (paper), average", fo_of(SimilarityMode::kOutputs, 0.05, 0), avg});
  variants.push_back(
      {"S outputs (paper), local_linear", fo_of(SimilarityMode::kOutputs, 0.05, 0), ll});
  variants.push_back({"S joint, average", fo_of(joint, 0.05, 0), avg});
  variants.push_back({"S joint, local_linear", fo_of(joint, 0.05, 0), ll});
  variants.push_back({"S joint, average, context u_k", fo_of(joint, 0.05, 0), avgc});
  variants.push_back({"S joint, local_linear, context u_k", fo_of(joint, 0.05, 0), llc});
  variants.push_back({"S joint, average, filtered context", fo_of(joint, 0.05, 0), avgf});
  variants.push_back({"S joint, local_linear, filtered context", fo_of(joint, 0.05, 0), llf});
  variants.push_back(
      {"S joint eps 0.02, local_linear, filtered context", fo_of(joint, 0.02, 0), llf});
  variants.push_back(
      {"S joint eps 0.05 band 0.1, local_linear, filtered context", fo_of(joint, 0.05, 0.1), llf});
  ChiOptions sch;
  sch.variant = ChiVariant::kScheduledLinear;
  sch.context_width = 0.15;
  sch.context_filter = 0.85;
  variants.push_back({"S joint, scheduled_linear, filtered context", fo_of(joint, 0.05, 0), sch});
  variants.push_back(
      {"S joint eps 0.02, scheduled_linear, filtered context", fo_of(joint, 0.02, 0), sch});
  variants.push_back(
      {"S joint eps 0.1, scheduled_linear, filtered context", fo_of(joint, 0.1, 0), sch});
  if (std::getenv("FMPC_SCHED") != nullptr) {
    for (double eps : {0.02, 0.05, 0.1}) {
      for (double w : {0.05, 0.1, 0.15, 0.2, 0.3}) {
        for (double lambda : {0.7, 0.78, 0.85, 0.9}) {
          for (double ridge : {1e-3, 1e-2}) {
            ChiOptions c = sch;
            c.context_width = w;
            c.context_filter = lambda;
            c.ridge = ridge;
            char name[128];
            std::snprintf(name, sizeof(name), "sched eps %.2f w %.2f lambda %.2f ridge %g", eps, w,
                          lambda, ridge);
            variants.push_back({name, fo_of(joint, eps, 0.0), c});
          }
        }
      }
    }
  }
  if (noise > 0.0) {
    // Noise-aware fits: σ of an increment = √2 × the output noise.
    ChiOptions schn = sch, llfn = llf;
    schn.increment_noise = llfn.increment_noise = std::sqrt(2.0) * noise;
    variants.push_back(
        {"S joint, scheduled_linear, filtered context, noise-aware", fo_of(joint, 0.05, 0), schn});
    variants.push_back(
        {"S joint, local_linear, filtered context, noise-aware", fo_of(joint, 0.05, 0), llfn});
  }
  const std::string kBest = "S joint, local_linear, filtered context";

  if (std::getenv("FMPC_DIAG") != nullptr) {
    for (double eps : {1e-4, 0.02}) {
      for (double w : {0.05, 0.1, 0.2}) {
        for (int nb : {16, 60, 400}) {
          for (double lambda : {0.0, 0.5, 0.78, 0.9, 1.0}) {
            ChiOptions c = ll;
            c.context_filter = lambda;
            c.context_width = w;
            c.neighbors = nb;
            char name[128];
            std::snprintf(name, sizeof(name), "diag eps %.4f w %.2f K %d lambda %g", eps, w, nb,
                          lambda);
            variants.push_back({name, fo_of(SimilarityMode::kJoint, eps, 0.0), c});
          }
        }
      }
    }
  }
  if (sweep) {
    for (double eps : {0.02, 0.05, 0.1}) {
      for (double band : {0.0, 0.1}) {
        for (double w : {0.0, 0.05, 0.1, 0.2}) {
          for (int nb : {16, 28, 60, 150}) {
            for (double ridge : {1e-3, 1e-1}) {
              ChiOptions c = ll;
              c.context_width = w;
              c.neighbors = nb;
              c.ridge = ridge;
              char name[128];
              std::snprintf(name, sizeof(name), "ll eps %.2f band %.2f w %.2f K %d ridge %g", eps,
                            band, w, nb, ridge);
              variants.push_back({name, fo_of(SimilarityMode::kJoint, eps, band), c});
            }
          }
        }
      }
    }
  }

  const FractalChi* best = nullptr;
  std::vector<FractalChi> chis;
  chis.reserve(variants.size());
  for (const Variant& v : variants) {
    ReductionSummary summary;
    auto s = ReduceRules(*rules, v.fo, &summary);
    if (!s.ok()) return 1;
    auto chi = FractalChi::Create(*s, v.co);
    if (!chi.ok()) {
      std::fprintf(stderr, "%s: %s\n", v.name.c_str(), std::string(chi.status().message()).c_str());
      return 1;
    }
    chis.push_back(std::move(*chi));
    const FractalChi& c = chis.back();
    const Sim sim = [&](const double* yh, const double* uh, const double* plan, int steps,
                        double* out) { c.Predict(yh, uh, plan, steps, out, nullptr); };
    rows.push_back(
        {v.name,
         {Rmse(sim, data.test[0], clean.test[0]), Rmse(sim, data.test[1], clean.test[1])},
         s->size(),
         s->bytes()});
    if (v.name == kBest) best = &c;
  }

  // Hybrid: blend R1 and the best fractal variant per step by R1's coverage.
  if (best != nullptr) {
    const Sim hybrid = [&](const double* yh, const double* uh, const double* plan, int steps,
                           double* out) {
      std::vector<double> o1(static_cast<size_t>(steps)), o2(static_cast<size_t>(steps));
      SimulateRawRules(*r1, yh, uh, plan, steps, o1.data(), r1_info.data());
      best->Predict(yh, uh, plan, steps, o2.data(), nullptr);
      for (int i = 0; i < steps; ++i) {
        const double w = r1_info[static_cast<size_t>(i)].coverage;
        out[i] = w * o1[static_cast<size_t>(i)] + (1.0 - w) * o2[static_cast<size_t>(i)];
      }
    };
    rows.push_back(
        {"hybrid: R1 and S (joint, local_linear, filtered context) by R1 coverage",
         {Rmse(hybrid, data.test[0], clean.test[0]), Rmse(hybrid, data.test[1], clean.test[1])},
         r1->size() + best->set().size(),
         0});
  }

  std::printf(
      "SISO CSTR, Ts 15 s, n = m = 3, %ld identification samples (APRBS seed 1, T_i in "
      "[405, 432] K, A_i = 1.00), test: APRBS seed 2, 600 samples; noise %.3f of span\n",
      static_cast<long>(data.id.y.rows()), noise);
  std::printf("|R| (R2 rules) = %d\n", rules->size());
  {
    auto s = ReduceRules(*rules, fo_of(SimilarityMode::kJoint, 0.05, 0));
    auto so = ReduceRules(*rules, fo_of(SimilarityMode::kOutputs, 0.05, 0));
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
  return 0;
}

}  // namespace
}  // namespace fmpc

int main(int argc, char** argv) { return fmpc::Main(argc, argv); }
