// Timings of τ and χ (docs/DESIGN.md §9): τ on 1,000,000 SISO CSTR R2 rules (< 1 s on one core) and
// a χ{S} 10-step prediction (< 5 µs). Each benchmark checks its answer and fails (SkipWithError)
// when it is wrong: a fast wrong answer must not pass.
//
//   fmpc_fractal_bench [--benchmark_filter=...]
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>
#include <vector>

#include "core/fractal/fractal_predictor.h"
#include "core/fractal/fractal_reducer.h"
#include "testing/cstr_fractal_tuning.h"
#include "testing/cstr_test_plant.h"

namespace fmpc {
namespace {

// R2 rules of one long APRBS identification run (cached: simulating 1e6 samples takes seconds).
const IncrementalRules& CstrRules(int rules) {
  static std::vector<std::pair<int, IncrementalRules>> cache;
  for (const auto& [n, r] : cache) {
    if (n == rules) return r;
  }
  testing::AprbsOptions a;
  a.seed = 1;
  const testing::CstrRun run =
      testing::ScaleCstrRun(testing::SimulateCstr(testing::Aprbs(rules + 4, a), 1.0));
  auto r = ExtractIncrementalRules({ScaledSegment{run.y, run.u}}, IncrementalLayout{});
  cache.emplace_back(rules, *r);
  return cache.back().second;
}

void BM_Tau(benchmark::State& state) {
  const IncrementalRules& rules = CstrRules(static_cast<int>(state.range(0)));
  FractalOptions o;  // joint, ε = 0.05, η = 1e-4
  o.mode = state.range(1) == 0 ? SimilarityMode::kJoint : SimilarityMode::kOutputs;
  o.keep_scales = state.range(2) != 0;
  ReductionSummary summary;
  std::optional<FractalRuleSet> last;
  for (auto _ : state) {
    auto s = ReduceRules(rules, o, &summary);
    if (!s.ok() || s->rules_represented() != rules.size() || s->size() >= rules.size() ||
        s->size() == 0) {
      state.SkipWithError("tau: wrong answer (every rule must be represented, S smaller than R)");
      return;
    }
    benchmark::DoNotOptimize(s->x.data());
    state.counters["S"] = static_cast<double>(s->size());
    state.counters["R_over_S_bytes"] =
        static_cast<double>(rules.bytes()) / static_cast<double>(s->bytes());
    last = *std::move(s);
  }
  // Fingerprint of S (FNV-1a of its blob, 32 bits): equal across builds iff S is bit-identical.
  if (last) {
    uint32_t h = 2166136261u;
    for (char ch : EncodeFractalRuleSet(*last)) {
      h = (h ^ static_cast<uint8_t>(ch)) * 16777619u;
    }
    state.counters["S_fnv"] = static_cast<double>(h);
  }
  state.counters["R"] = static_cast<double>(rules.size());
  state.SetItemsProcessed(state.iterations() * rules.size());
}
BENCHMARK(BM_Tau)
    ->Args({1'000'000, 0, 1})
    ->Args({1'000'000, 0, 0})
    ->Args({1'000'000, 1, 1})
    ->Args({100'000, 0, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// χ{S} 10 steps over a fixed set of test windows; checked against the plant.
void BM_Chi10Step(benchmark::State& state) {
  const IncrementalRules& rules = CstrRules(2000);
  FractalOptions fo;
  fo.epsilon = 0.05;
  auto s = ReduceRules(rules, fo);
  ChiOptions co;
  co.variant = static_cast<ChiVariant>(state.range(0));
  if (co.variant == ChiVariant::kLocalLinear) {
    co = testing::CstrChiOptions();
  } else if (co.variant == ChiVariant::kScheduledLinear) {
    co.context_width = 0.15;
    co.context_filter = 0.85;
  }
  auto chi = FractalChi::Create(*s, co);
  testing::AprbsOptions a;
  a.seed = 2;
  const testing::CstrRun test =
      testing::ScaleCstrRun(testing::SimulateCstr(testing::Aprbs(600, a), 1.0));
  struct Window {
    double yh[4], uh[3], plan[10], truth;
  };
  std::vector<Window> windows;
  for (int k = 3; k + 10 < test.y.rows(); ++k) {
    Window w;
    for (int j = 0; j < 4; ++j) w.yh[j] = test.y(k - 3 + j, 0);
    for (int j = 0; j < 3; ++j) w.uh[j] = test.u(k - 3 + j, 0);
    for (int j = 0; j < 10; ++j) w.plan[j] = test.u(k + j, 0);
    w.truth = test.y(k + 10, 0);
    windows.push_back(w);
  }
  double out[10];
  double se = 0.0;
  uint32_t fnv = 2166136261u;  // fingerprint of every predicted bit (equal iff identical)
  for (const Window& w : windows) {
    chi->Predict(w.yh, w.uh, w.plan, 10, out, nullptr);
    se += (out[9] - w.truth) * (out[9] - w.truth);
    for (double v : out) {
      uint64_t bits;
      std::memcpy(&bits, &v, sizeof bits);
      for (int b = 0; b < 8; ++b) fnv = (fnv ^ static_cast<uint8_t>(bits >> (8 * b))) * 16777619u;
    }
  }
  const double rmse = std::sqrt(se / static_cast<double>(windows.size()));
  if (!(rmse < 0.03)) {
    state.SkipWithError("chi: 10-step RMSE above 0.03 (scaled): wrong answer");
    return;
  }
  size_t i = 0;
  for (auto _ : state) {
    const Window& w = windows[i++ % windows.size()];
    chi->Predict(w.yh, w.uh, w.plan, 10, out, nullptr);
    benchmark::DoNotOptimize(out);
  }
  state.counters["S"] = static_cast<double>(s->size());
  state.counters["rmse"] = rmse;
  state.counters["pred_fnv"] = static_cast<double>(fnv);
}
// 0: average, 1: local_linear + filtered context, 2: scheduled_linear + filtered context.
BENCHMARK(BM_Chi10Step)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond);

// The NMPC's call: engineering units, 10 steps, with the exact 10 × 10 Jacobian.
// 1: local_linear (16 neighbours), 2: scheduled_linear, 3: local_linear with the fixed bandwidth
// 0.5 (the smooth χ), each with the filtered context.
void BM_PredictorWithJacobian(benchmark::State& state) {
  FractalOptions fo;
  auto s = ReduceRules(CstrRules(2000), fo);
  const bool smooth = state.range(0) == 3;
  ChiOptions co;
  co.variant = smooth ? ChiVariant::kLocalLinear : static_cast<ChiVariant>(state.range(0));
  co.context_width = co.variant == ChiVariant::kScheduledLinear ? 0.15 : 0.1;
  co.context_filter = co.variant == ChiVariant::kScheduledLinear ? 0.85 : 0.78;
  co.neighbors = smooth ? 0 : 16;
  co.bandwidth = smooth ? 0.5 : 0.0;
  auto pred = FractalRulePredictor::Create(*s, {testing::CstrTestPlant::kOutputRange},
                                           {testing::CstrTestPlant::kInputRange}, co);
  testing::AprbsOptions a;
  a.seed = 3;
  const testing::CstrRun run = testing::SimulateCstr(testing::Aprbs(60, a), 1.0);
  History h{run.y.middleRows(20, 4).transpose(), run.u.middleRows(20, 3).transpose()};
  const Eigen::MatrixXd plan = run.u.middleRows(23, 10).transpose();
  Eigen::MatrixXd p, jac;
  for (auto _ : state) {
    if (!(*pred)->Predict(h, plan, &p, &jac, nullptr).ok() || jac.rows() != 10 ||
        !jac.allFinite() || std::abs(p(0, 9) - run.y(33, 0)) > 0.01) {
      state.SkipWithError("predictor: failed or wrong");
      return;
    }
    benchmark::DoNotOptimize(jac.data());
  }
}
BENCHMARK(BM_PredictorWithJacobian)->Arg(1)->Arg(2)->Arg(3)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace fmpc

BENCHMARK_MAIN();
