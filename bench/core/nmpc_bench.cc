// OptimizeMove in process (docs/DESIGN.md §9: SISO N0 = 10 p50 < 2 ms and MIMO N0 = 10, Nc = 3
// p50 < 10 ms over gRPC, so in process must be well under), with the LTI LinearPredictor.
//
// Each benchmark runs a closed loop: the plant is the predictor itself, the set-point switches
// every 20 samples, and every call is one OptimizeMove with the previous plan as warm start.
// Counters: p50_us / p99_us (per call), iterations (mean Ipopt iterations per call), and
// full_solve_fraction. Answers are checked: a move outside the bounds or rate limits, or any
// call that is not answered by a usable solve, fails the benchmark (SkipWithError).
//
// The Hessian argument compares Gauss–Newton (0, the default) with Ipopt's limited-memory
// BFGS (1). BM_OptimizeMoveRawRules compares the raw rule predictor's t-norms (0 min,
// 1 product, 2 soft-min) in a closed loop on a nonlinear toy plant the rules were built from:
// iterations, objective and IAE per call are the measurement docs/DESIGN.md §6 asks for.
//
//   fmpc_nmpc_bench --benchmark_min_time=2
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "core/nmpc/linear_predictor.h"
#include "core/nmpc/nmpc.h"
#include "core/rules/raw_rule_predictor.h"
#include "core/rules/raw_rule_set.h"
#include "testing/nmpc_test_models.h"

namespace fmpc {
namespace {

using ::fmpc::testing::BoxedNmpcOptions;

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t i = std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())));
  return v[i];
}

// Shifts a history window by one sample.
void Push(Eigen::MatrixXd* window, const Eigen::VectorXd& newest) {
  const Eigen::Index c = window->cols();
  if (c == 0) return;
  if (c > 1) {
    const Eigen::MatrixXd tail = window->rightCols(c - 1);
    window->leftCols(c - 1) = tail;
  }
  window->col(c - 1) = newest;
}

// One OptimizeMove, its wall time in µs appended to `times_us`; on an error the benchmark is
// skipped with it and nothing is returned.
std::optional<NmpcResult> TimedOptimizeMove(benchmark::State& state, Nmpc& nmpc,
                                            const NmpcRequest& request,
                                            std::vector<double>* times_us) {
  const auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<NmpcResult> result = nmpc.OptimizeMove(request);
  const auto t1 = std::chrono::steady_clock::now();
  if (!result.ok()) {
    state.SkipWithError(std::string(result.status().message()).c_str());
    return std::nullopt;
  }
  times_us->push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  return *std::move(result);
}

void RunClosedLoop(benchmark::State& state, const LinearPredictor& plant, NmpcOptions options,
                   const std::vector<Eigen::VectorXd>& setpoints) {
  options.hessian = state.range(0) == 0 ? HessianApproximation::kGaussNewton
                                        : HessianApproximation::kLimitedMemory;
  auto nmpc_or = Nmpc::Create(&plant, options);
  if (!nmpc_or.ok()) {
    state.SkipWithError(std::string(nmpc_or.status().message()).c_str());
    return;
  }
  Nmpc& nmpc = **nmpc_or;
  const int ny = plant.ny(), nu = plant.nu();
  History h;
  h.y = Eigen::MatrixXd::Zero(ny, plant.output_order() + 1);
  h.u = Eigen::MatrixXd::Zero(nu, plant.input_order());
  Eigen::VectorXd u_prev = Eigen::VectorXd::Zero(nu);
  std::vector<double> times_us;
  double iterations = 0.0;
  int64_t calls = 0, full = 0;
  for (auto _ : state) {
    NmpcRequest request;
    request.history = h;
    request.last_input = u_prev;
    request.setpoint = setpoints[static_cast<size_t>(calls / 20) % setpoints.size()];
    const std::optional<NmpcResult> result = TimedOptimizeMove(state, nmpc, request, &times_us);
    if (!result) return;
    const Eigen::VectorXd& u = result->move;
    for (int c = 0; c < nu; ++c) {
      const bool ok = u[c] >= options.u_min[c] - 1e-9 && u[c] <= options.u_max[c] + 1e-9 &&
                      std::abs(u[c] - u_prev[c]) <= options.du_max[c] + 1e-9;
      if (!ok) {
        state.SkipWithError("move outside bounds or rate limits");
        return;
      }
    }
    if (result->rung != Rung::kFullSolve && result->rung != Rung::kRelaxedSolve) {
      state.SkipWithError(("not solved: " + result->fallback_reason).c_str());
      return;
    }
    if (result->rung == Rung::kFullSolve) ++full;
    iterations += result->full_solve.iterations;
    ++calls;
    // The plant is the model (the benchmark measures the optimizer, not model error).
    state.PauseTiming();
    Eigen::MatrixXd next;
    (void)plant.Predict(h, u, &next, nullptr, nullptr);
    Push(&h.y, next.col(0));
    Push(&h.u, u);
    u_prev = u;
    state.ResumeTiming();
  }
  state.counters["p50_us"] = Percentile(times_us, 0.50);
  state.counters["p99_us"] = Percentile(times_us, 0.99);
  state.counters["iterations"] = calls > 0 ? iterations / static_cast<double>(calls) : 0.0;
  state.counters["full_solve_fraction"] =
      calls > 0 ? static_cast<double>(full) / static_cast<double>(calls) : 0.0;
}

// SISO, N0 = Nc = 10, Q = 1, small R, |u| <= `u_bound` and |Δu| <= `du_max`; the set-point
// steps between 1 and -0.5.
void RunSisoN10(benchmark::State& state, double u_bound, double du_max) {
  const LinearPredictor plant = testing::SisoArx();
  RunClosedLoop(state, plant, BoxedNmpcOptions(1, 10, 10, 0.01, u_bound, du_max),
                {Eigen::VectorXd::Constant(1, 1.0), Eigen::VectorXd::Constant(1, -0.5)});
}

// Bounds and rates that bind on the set-point steps.
void BM_OptimizeMoveSisoN10(benchmark::State& state) { RunSisoN10(state, 1.0, 0.2); }
BENCHMARK(BM_OptimizeMoveSisoN10)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// No constraints: one Newton step for Gauss–Newton.
void BM_OptimizeMoveSisoN10Unconstrained(benchmark::State& state) {
  RunSisoN10(state, 1e300, 1e300);
}
BENCHMARK(BM_OptimizeMoveSisoN10Unconstrained)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// 2×2, N0 = 10, Nc = 3, bounds, rates and a soft output limit.
void BM_OptimizeMove2x2N10Nc3(benchmark::State& state) {
  const LinearPredictor plant = testing::TwoByTwoArx();
  NmpcOptions o = BoxedNmpcOptions(2, 10, 3, 0.01, 1.0, 0.2);
  o.soft_limits.y_max = Eigen::VectorXd::Constant(2, 1.2);
  Eigen::VectorXd a(2), b(2);
  a << 1.0, -0.5;
  b << -0.5, 0.8;
  RunClosedLoop(state, plant, o, {a, b});
}
BENCHMARK(BM_OptimizeMove2x2N10Nc3)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

// The toy plant y+ = 0.6 y + 0.2 y₋₁ + 0.5 tanh(u) + 0.1 u₋₁ / (1 + y²).
double ToyStep(double y0, double y1, double u0, double u1) {
  return 0.6 * y0 + 0.2 * y1 + 0.5 * std::tanh(u0) + 0.1 * u1 / (1.0 + y0 * y0);
}

RawRulePredictor ToyRules(TNorm t_norm) {
  ModelSpec spec;
  spec.output_tags = {"y"};
  spec.input_tags = {"u"};
  spec.output_ranges = {{-2.5, 2.5}};
  spec.input_ranges = {{-1.2, 1.2}};
  spec.ts_us = 1'000'000;
  spec.output_order = 1;
  spec.input_order = 1;
  spec.rules.alpha = 0.002;
  // Wider than the data-derived β (≈ 0.003 here): with β that narrow one rule answers each
  // query, the prediction is flat in the plan, and the optimizer never moves (docs/DESIGN.md §10's
  // "raw R1 does not move").
  spec.rules.beta = 0.05;
  spec.rules.t_norm = t_norm;
  // Amplitude-modulated PRBS in [−1, 1], held 2–8 samples.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> level(-1.0, 1.0);
  std::uniform_int_distribution<int> hold(2, 8);
  const int rows = 20000;
  AlignedSegment seg;
  seg.ts_us = spec.ts_us;
  seg.values.resize(rows, 2);
  double y0 = 0.0, y1 = 0.0, u0 = 0.0, u1 = 0.0;
  for (int k = 0, left = 0; k < rows; ++k) {
    if (left-- <= 0) {
      u0 = level(rng);
      left = hold(rng);
    }
    seg.values(k, 0) = y0;
    seg.values(k, 1) = u0;
    const double next = ToyStep(y0, y1, u0, u1);
    y1 = y0;
    y0 = next;
    u1 = u0;
  }
  const std::vector<AlignedSegment> segs = {seg};
  return RawRulePredictor(RawRuleSet::Build(spec, segs).value());
}

void BM_OptimizeMoveRawRules(benchmark::State& state) {
  const TNorm t_norm = state.range(0) == 0   ? TNorm::kMin
                       : state.range(0) == 1 ? TNorm::kProduct
                                             : TNorm::kSoftMin;
  const RawRulePredictor rules = ToyRules(t_norm);
  NmpcOptions o = BoxedNmpcOptions(1, 10, 4, 0.01, 1.0, 0.3);
  o.time_budget_s = 0.2;
  auto nmpc_or = Nmpc::Create(&rules, o);
  if (!nmpc_or.ok()) {
    state.SkipWithError(std::string(nmpc_or.status().message()).c_str());
    return;
  }
  Nmpc& nmpc = **nmpc_or;
  History h;
  h.y = Eigen::MatrixXd::Zero(1, 2);
  h.u = Eigen::MatrixXd::Zero(1, 1);
  double u_prev = 0.0, iterations = 0.0, objective = 0.0, iae = 0.0;
  int64_t calls = 0, solved = 0;
  std::vector<double> times_us;
  for (auto _ : state) {
    const double ys = (calls / 20) % 2 == 0 ? 1.0 : -0.5;
    NmpcRequest request;
    request.history = h;
    request.setpoint = Eigen::MatrixXd::Constant(1, 1, ys);
    const std::optional<NmpcResult> result = TimedOptimizeMove(state, nmpc, request, &times_us);
    if (!result) return;
    const double u = result->move[0];
    if (u < -1.0 - 1e-9 || u > 1.0 + 1e-9 || std::abs(u - u_prev) > 0.3 + 1e-9) {
      state.SkipWithError("move outside bounds or rate limits");
      return;
    }
    if (result->rung == Rung::kFullSolve || result->rung == Rung::kRelaxedSolve) ++solved;
    iterations += result->full_solve.iterations;
    if (std::isfinite(result->objective)) objective += result->objective;
    ++calls;
    state.PauseTiming();
    const double next = ToyStep(h.y(0, 1), h.y(0, 0), u, h.u(0, 0));
    h.y(0, 0) = h.y(0, 1);
    h.y(0, 1) = next;
    h.u(0, 0) = u;
    u_prev = u;
    iae += std::abs(next - ys);
    state.ResumeTiming();
  }
  const double n = calls > 0 ? static_cast<double>(calls) : 1.0;
  state.counters["p50_us"] = Percentile(times_us, 0.50);
  state.counters["p99_us"] = Percentile(times_us, 0.99);
  state.counters["iterations"] = iterations / n;
  state.counters["objective"] = objective / n;
  state.counters["iae_per_step"] = iae / n;
  state.counters["solved_fraction"] = static_cast<double>(solved) / n;
}
BENCHMARK(BM_OptimizeMoveRawRules)
    ->Arg(0)
    ->Arg(1)
    ->Arg(2)
    ->Iterations(200)
    ->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace fmpc

BENCHMARK_MAIN();
