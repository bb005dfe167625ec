// R1 fuzzy prediction (eq. 8–9) through the k-d tree versus the linear-scan baseline, at 10^5
// and 10^6 rules, SISO with n = m = 3 (8 antecedent elements) and MIMO 2 × 2 with n = m = 2
// (12 elements) at 10^5; the 10-step RawRulePredictor with and without its Jacobian; building
// R1 from 10^6 samples.
//
// Rules come from a simulated nonlinear first-order plant (scaled units) driven by an
// amplitude-modulated random staircase, so they lie where real plant windows lie, not uniformly
// in the 8-cube. Queries are training windows nudged off the data. Before timing, every query is
// answered both ways and the answers must be bit-identical; each timed loop's checksum is then
// compared with the reference, so a fast wrong answer fails the run.
//
//   fmpc_rules_bench --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <map>
#include <memory>
#include <random>
#include <vector>

#include "core/rules/raw_rule_predictor.h"
#include "core/rules/raw_rule_set.h"

namespace fmpc {
namespace {

constexpr int kQueries = 256;

// SISO n = m = 3 (8 antecedent elements), or MIMO 2 × 2 with n = m = 2 (12 elements).
ModelSpec BenchSpec(bool mimo) {
  ModelSpec s;
  s.output_tags = {"y"};
  s.input_tags = {"u"};
  s.output_ranges = {{0.0, 1.0}};
  s.input_ranges = {{0.0, 1.0}};
  if (mimo) {
    s.output_tags.push_back("y2");
    s.input_tags.push_back("u2");
    s.output_ranges.push_back({0.0, 1.0});
    s.input_ranges.push_back({0.0, 1.0});
  }
  s.ts_us = 15'000'000;
  s.output_order = mimo ? 2 : 3;
  s.input_order = mimo ? 2 : 3;
  s.rules.alpha = 0.005;
  s.rules.beta = 0.02;
  s.rules.t_norm = TNorm::kMin;
  return s;
}

// Columns y (and y2), u (and u2). The MIMO plant couples the loops like a two-point column.
Eigen::MatrixXd PlantTrajectory(int64_t rows, unsigned seed, bool mimo) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> level(0.05, 0.95);
  std::uniform_int_distribution<int> hold(1, 8);
  std::normal_distribution<double> noise(0.0, 0.002);
  const int ny = mimo ? 2 : 1;
  Eigen::MatrixXd seg(rows, 2 * ny);
  double y = 0.5, y2 = 0.5, u = 0.5, u2 = 0.5;
  int left = 0, left2 = 0;
  for (int64_t k = 0; k < rows; ++k) {
    if (left-- <= 0) {
      u = level(rng);
      left = hold(rng);
    }
    if (left2-- <= 0) {
      u2 = level(rng);
      left2 = hold(rng);
    }
    seg(k, 0) = y + noise(rng);
    if (mimo) seg(k, 1) = y2 + noise(rng);
    seg(k, ny) = u;
    if (mimo) seg(k, ny + 1) = u2;
    const double next = 0.75 * y + 0.25 * (0.5 + 0.45 * std::sin(3.0 * (u - 0.5))) +
                        0.05 * y * (u - 0.5) + (mimo ? 0.1 * (u2 - 0.5) : 0.0);
    y2 = 0.8 * y2 + 0.2 * (0.3 + 0.4 * u2 * u) + 0.05 * (y - 0.5);
    y = next;
  }
  return seg;
}

struct Fixture {
  RawRuleSet rules;
  std::vector<std::vector<double>> queries;
  std::vector<double> reference;  // index answer per query, checked equal to the scan's
  double reference_sum = 0.0;
  double mean_candidates = 0.0;
  double mean_fired = 0.0;
  double extrapolated = 0.0;
  bool ok = false;
};

const Fixture& GetFixture(int64_t n_rules, bool mimo = false) {
  static std::map<std::pair<int64_t, bool>, std::unique_ptr<Fixture>> cache;
  auto& slot = cache[{n_rules, mimo}];
  if (slot) return *slot;
  slot = std::make_unique<Fixture>();
  Fixture& f = *slot;
  const ModelSpec spec = BenchSpec(mimo);
  const int lag = std::max(spec.output_order, spec.input_order);
  const std::vector<Eigen::MatrixXd> segs = {PlantTrajectory(n_rules + lag + 1, 42, mimo)};
  auto set = RawRuleSet::BuildFromScaled(spec, segs);
  if (!set.ok() || set->size() != n_rules) return f;
  f.rules = *std::move(set);
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int64_t> pick(0, n_rules - 1);
  std::uniform_real_distribution<double> nudge(-0.01, 0.01);
  for (int q = 0; q < kQueries; ++q) {
    const std::span<const double> a = f.rules.antecedent(pick(rng));
    std::vector<double> z(a.begin(), a.end());
    for (double& v : z) v += nudge(rng);
    f.queries.push_back(std::move(z));
  }
  f.ok = true;
  for (const std::vector<double>& z : f.queries) {
    double yi[2] = {0.0, 0.0}, ys[2] = {0.0, 0.0};
    const FuzzyStepInfo ii = f.rules.PredictStep(z.data(), yi, RuleSearch::kIndex);
    const FuzzyStepInfo is = f.rules.PredictStep(z.data(), ys, RuleSearch::kLinearScan);
    if (std::bit_cast<uint64_t>(yi[0]) != std::bit_cast<uint64_t>(ys[0]) ||
        std::bit_cast<uint64_t>(yi[1]) != std::bit_cast<uint64_t>(ys[1]) ||
        ii.candidates != is.candidates || ii.fired != is.fired) {
      f.ok = false;
    }
    f.reference.push_back(yi[0]);
    f.reference_sum += yi[0];
    f.mean_candidates += static_cast<double>(ii.candidates) / kQueries;
    f.mean_fired += static_cast<double>(ii.fired) / kQueries;
    f.extrapolated += ii.extrapolated ? 1.0 / kQueries : 0.0;
  }
  return f;
}

void BM_FuzzyPredict(benchmark::State& state, RuleSearch search, bool mimo) {
  const Fixture& f = GetFixture(state.range(0), mimo);
  if (!f.ok) {
    state.SkipWithError("index and linear scan disagree, or the rule set failed to build");
    return;
  }
  size_t q = 0;
  double sum = 0.0;
  int64_t answered = 0;
  for (auto _ : state) {
    double yv[2] = {0.0, 0.0};
    f.rules.PredictStep(f.queries[q].data(), yv, search);
    const double y = yv[0];
    benchmark::DoNotOptimize(y);
    if (y != f.reference[q]) {
      state.SkipWithError("answer differs from the reference");
      return;
    }
    sum += y;
    ++answered;
    q = (q + 1) % f.queries.size();
  }
  benchmark::DoNotOptimize(sum);
  state.SetItemsProcessed(answered);
  state.counters["rules"] = static_cast<double>(f.rules.size());
  state.counters["candidates"] = f.mean_candidates;
  state.counters["fired"] = f.mean_fired;
  state.counters["extrap_frac"] = f.extrapolated;
  state.counters["MB"] = static_cast<double>(f.rules.MemoryBytes()) / 1e6;
}

void BM_Index(benchmark::State& state) { BM_FuzzyPredict(state, RuleSearch::kIndex, false); }
void BM_LinearScan(benchmark::State& state) {
  BM_FuzzyPredict(state, RuleSearch::kLinearScan, false);
}
void BM_IndexMimo(benchmark::State& state) { BM_FuzzyPredict(state, RuleSearch::kIndex, true); }
void BM_LinearScanMimo(benchmark::State& state) {
  BM_FuzzyPredict(state, RuleSearch::kLinearScan, true);
}

BENCHMARK(BM_Index)->Arg(100'000)->Arg(1'000'000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_LinearScan)->Arg(100'000)->Arg(1'000'000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_IndexMimo)->Arg(100'000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_LinearScanMimo)->Arg(100'000)->Unit(benchmark::kMicrosecond);

// Building R1 (windows, leaf reordering, k-d tree) from 10^6 scaled samples.
void BM_Build(benchmark::State& state) {
  const ModelSpec spec = BenchSpec(false);
  const std::vector<Eigen::MatrixXd> segs = {PlantTrajectory(state.range(0) + 4, 42, false)};
  int64_t rules = 0;
  for (auto _ : state) {
    auto set = RawRuleSet::BuildFromScaled(spec, segs);
    if (!set.ok() || set->size() != state.range(0)) {
      state.SkipWithError("build failed or lost windows");
      return;
    }
    rules = set->size();
    benchmark::DoNotOptimize(rules);
  }
  state.counters["rules"] = static_cast<double>(rules);
}
BENCHMARK(BM_Build)->Arg(1'000'000)->Iterations(2)->Unit(benchmark::kMillisecond);

// 10-step prediction through the Predictor interface (engineering units, SISO, n = m = 3).
void BM_Predictor10Step(benchmark::State& state) {
  const Fixture& f = GetFixture(state.range(0));
  if (!f.ok) {
    state.SkipWithError("rule set failed to build");
    return;
  }
  const bool with_jacobian = state.range(1) != 0;
  const RawRulePredictor p(f.rules);
  History h;
  h.y.resize(1, 4);
  h.u.resize(1, 3);
  const std::vector<double>& z = f.queries[0];
  for (int c = 0; c < 4; ++c) h.y(0, c) = z[static_cast<size_t>(3 - c)];
  for (int c = 0; c < 3; ++c) h.u(0, c) = z[static_cast<size_t>(7 - c)];
  const Eigen::MatrixXd plan = Eigen::MatrixXd::Constant(1, 10, z[4]);
  Eigen::MatrixXd pred, jac;
  PredictionQuality quality;
  Eigen::MatrixXd first;
  if (!p.Predict(h, plan, &first, nullptr, nullptr).ok()) {
    state.SkipWithError("predict failed");
    return;
  }
  for (auto _ : state) {
    const absl::Status s = p.Predict(h, plan, &pred, with_jacobian ? &jac : nullptr, &quality);
    benchmark::DoNotOptimize(pred.data());
    if (!s.ok() || !pred.isApprox(first, 1e-12)) {
      state.SkipWithError("prediction changed between calls");
      return;
    }
  }
  state.counters["extrapolated_steps"] = quality.extrapolated_steps;
}

BENCHMARK(BM_Predictor10Step)
    ->Args({100'000, 0})
    ->Args({100'000, 1})
    ->ArgNames({"rules", "jacobian"})
    ->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace fmpc

BENCHMARK_MAIN();
