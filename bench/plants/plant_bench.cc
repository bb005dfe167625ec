// Plant simulation speed, in simulated minutes per wall second (docs/DESIGN.md §9: the column must
// run ≥ 1000× faster than real time, i.e. ≥ 16.7 simulated min/s).
//
//   fmpc_plants_bench --benchmark_filter=Column
//
// Each run checks its answer: the column run (400 one-minute samples after x_F 0.3 → 0.2, inputs
// at nominal) must end where a tightly-toleranced dense-Jacobian reference run ends, and a run
// without the disturbance must stay at the steady state; otherwise the benchmark fails.
#include <cmath>
#include <memory>

#include "benchmark/benchmark.h"
#include "plants/column.h"
#include "plants/cstr.h"
#include "plants/plant.h"
#include "plants/steady_state.h"

namespace fmpc {
namespace {

constexpr int kMinutes = 400;

struct ColumnRun {
  Eigen::VectorXd y_end;
  bool ok = false;
};

ColumnRun RunColumn(const Eigen::VectorXd& x0, double x_f, const PlantOptions& options) {
  ColumnRun run;
  auto plant = Plant::Create(std::make_unique<ColumnModel>(), options);
  if (!plant.ok() || !(*plant)->SetState(x0).ok()) return run;
  const Eigen::VectorXd u = (*plant)->model().nominal_input();
  const Eigen::VectorXd d = Eigen::VectorXd::Constant(1, x_f);
  for (int k = 0; k < kMinutes; ++k) {
    if (!(*plant)->Step(u, d, 1.0).ok()) return run;
  }
  run.y_end = (*plant)->TrueOutputs();
  run.ok = true;
  return run;
}

const SteadyStateSummary& ColumnSteadyState() {
  static const SteadyStateSummary* ss = [] {
    ColumnModel m;
    return new SteadyStateSummary(*SolveSteadyState(m, m.nominal_input(), m.nominal_disturbance()));
  }();
  return *ss;
}

const ColumnRun& Reference() {
  static const ColumnRun* ref = [] {
    PlantOptions o;
    o.rtol = 1e-10;
    o.force_dense_jacobian = true;
    return new ColumnRun(RunColumn(ColumnSteadyState().x, 0.2, o));
  }();
  return *ref;
}

void BM_ColumnSimulation(benchmark::State& state) {
  PlantOptions o;
  o.force_dense_jacobian = state.range(0) == 0;
  const double x_f = state.range(1) == 1 ? 0.2 : 0.3;
  ColumnRun run;
  for (auto _ : state) {
    run = RunColumn(ColumnSteadyState().x, x_f, o);
    benchmark::DoNotOptimize(run.y_end.data());
  }
  const Eigen::VectorXd expected = x_f == 0.2 ? Reference().y_end : ColumnSteadyState().y;
  if (!run.ok || !Reference().ok || (run.y_end - expected).cwiseAbs().maxCoeff() > 2e-5) {
    state.SkipWithError("column run does not match the reference answer");
    return;
  }
  state.counters["sim_min_per_s"] =
      benchmark::Counter(kMinutes, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["x_D_end"] = run.y_end[0];
  state.SetLabel(o.force_dense_jacobian ? "dense" : "banded");
}
// Args: {jacobian: 0 dense / 1 banded, disturbance: 0 none / 1 x_F → 0.2}
BENCHMARK(BM_ColumnSimulation)
    ->Args({1, 1})
    ->Args({0, 1})
    ->Args({1, 0})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_CstrSimulation(benchmark::State& state) {
  CstrModel m;
  const SteadyStateSummary ss = *SolveSteadyState(m, m.nominal_input(), m.nominal_disturbance());
  const Eigen::VectorXd d = Eigen::VectorXd::Constant(1, 1.05);
  double r_end = 0.0;
  for (auto _ : state) {
    auto plant = Plant::Create(std::make_unique<CstrModel>());
    (void)(*plant)->SetState(ss.x);
    for (int k = 0; k < 200; ++k) (void)(*plant)->Step(m.nominal_input(), d, 15.0);
    r_end = (*plant)->TrueOutputs()[0];
  }
  if (std::abs(r_end - 0.5304) > 1e-4) {
    state.SkipWithError("CSTR did not settle at the A_i = 1.05 steady state");
    return;
  }
  // 200 samples of 15 s = 50 simulated minutes.
  state.counters["sim_min_per_s"] =
      benchmark::Counter(50.0, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_CstrSimulation)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace fmpc

BENCHMARK_MAIN();
