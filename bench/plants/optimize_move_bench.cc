// OptimizeMove in process on the windows of real closed-loop runs (benchmarks and scaling tables;
// docs/PERFORMANCE.md "OptimizeMove in process").
//
// Each workload first runs a closed loop with NmpcController (bench/plants/nmpc_workloads.h),
// recording every NmpcRequest; the benchmark then replays those windows in order on a fresh
// fmpc::Nmpc (so warm starts and the eq. 7 bias state evolve as in the loop; Reset between
// passes) and times each Nmpc::OptimizeMove with steady_clock, with the controller's options
// (ramp screening included where the tuning uses it: the CSTR and column S rows). Counters:
// p50_us, p99_us, mean_us per call (wall), cpu_p50_us / cpu_p99_us (the calling thread's CPU
// time, CLOCK_THREAD_CPUTIME_ID: the better figure when other jobs load the machine),
// iterations and max_iterations (Ipopt, per call), f_evals / g_evals (predictions without /
// with Jacobian per call), full_solve_fraction, windows, and rules (|S| or |R1|).
//
// Every answer is checked (move finite, inside the bounds, within du_max of u_{k−1}); a
// violation fails the benchmark (SkipWithError) and the program exits with status 1.
//
//   BM_Cstr/S, BM_Cstr/R1        Fig. 7 CSTR, N0 = 10, Nc = 3, S resp. R1, each on its own loop
//   BM_CstrSqp/0, /1             S with the SQP solver on its own Fig. 7 loop / on BM_Cstr/S's
//   windows BM_ColumnSqp                 BM_Column with the SQP solver, on its own loop
//   BM_CstrSideBySide            S and R1 alternating on the same (S loop's) windows; ratio
//   BM_CstrTolerance/k           S on the Fig. 7 windows with Ipopt tol 10^−k (k = 8 default)
//   BM_Predict/{S,R1}/{0,1}      one 10-step Predict on the Fig. 7 windows, without / with Jacobian
//   BM_EvaluationProbe           predictions per OptimizeMove (S, Fig. 7) and how many repeat a
//   plan BM_Column/S                  column, fig14 pairing (2×2) noise-free, N0 = 10, Nc = 3
//   BM_ScalingN0/N0              S on the Fig. 7 windows, N0 ∈ {5, 10, 20, 40}, Nc = 3
//   BM_ScalingS/target           S of about `target` representatives (ε chosen by bisection)
//   BM_ScalingSize/k             LTI k×k, N0 = 10, Nc = 3, on its own closed loop
//
//   fmpc_optimize_move_bench --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "bench/plants/nmpc_workloads.h"
#include "core/fractal/fractal_reducer.h"
#include "core/nmpc/linear_predictor.h"
#include "testing/cstr_fractal_tuning.h"

namespace fmpc {
namespace {

bool g_failed = false;

void Fail(benchmark::State& state, const std::string& what) {
  g_failed = true;
  std::fprintf(stderr, "FAILED: %s\n", what.c_str());
  state.SkipWithError(what.c_str());
}

template <typename T>
const T* Must(const absl::StatusOr<T>& v, const char* what) {
  if (!v.ok()) {
    std::fprintf(stderr, "workload %s: %s\n", what, std::string(v.status().message()).c_str());
    g_failed = true;
    return nullptr;
  }
  return &*v;
}

// ---- workloads, built once ----

const IdentifiedData* CstrData() {
  static const absl::StatusOr<IdentifiedData> d = IdentifyCstr(4000);
  return Must(d, "cstr identification");
}

const FractalBuild* CstrS() {
  static const absl::StatusOr<FractalBuild> s = []() -> absl::StatusOr<FractalBuild> {
    const IdentifiedData* d = CstrData();
    if (d == nullptr) return absl::InternalError("no data");
    return BuildFractal(*d, testing::CstrReduceOptions(), testing::CstrChiOptions());
  }();
  return Must(s, "cstr S");
}

RawRulePredictor* CstrR1() {
  static absl::StatusOr<std::unique_ptr<RawRulePredictor>> r =
      []() -> absl::StatusOr<std::unique_ptr<RawRulePredictor>> {
    const IdentifiedData* d = CstrData();
    if (d == nullptr) return absl::InternalError("no data");
    return BuildRaw(*d, TNorm::kMin);
  }();
  if (Must(r, "cstr R1") == nullptr) return nullptr;
  return r->get();
}

Scenario Fig(const char* name) {
  absl::StatusOr<Scenario> s = FindScenario(name);
  return s.ok() ? *s : Scenario();
}

const RecordedLoop* Fig7LoopS() {
  static const absl::StatusOr<RecordedLoop> l = []() -> absl::StatusOr<RecordedLoop> {
    const FractalBuild* s = CstrS();
    if (s == nullptr) return absl::InternalError("no S");
    return RecordClosedLoop(Fig("fig7"), s->predictor.get(), CstrFractalController());
  }();
  const RecordedLoop* p = Must(l, "fig7 loop with S");
  if (p != nullptr) {
    static bool printed = false;
    if (!printed) {
      printed = true;
      std::fprintf(stderr, "fig7 loop with S: IAE %.4f, %zu windows, rung-1 %d/%d\n",
                   p->result.outputs.at(0).iae, p->requests.size(), p->stats.rung_count[0],
                   p->stats.moves);
    }
  }
  return p;
}

NmpcControllerOptions WithSqp(NmpcControllerOptions o) {
  o.nmpc.solver = MoveSolver::kSqp;
  return o;
}

const RecordedLoop* Fig7LoopSqp() {
  static const absl::StatusOr<RecordedLoop> l = []() -> absl::StatusOr<RecordedLoop> {
    const FractalBuild* s = CstrS();
    if (s == nullptr) return absl::InternalError("no S");
    return RecordClosedLoop(Fig("fig7"), s->predictor.get(), WithSqp(CstrFractalController()));
  }();
  return Must(l, "fig7 loop with S, SQP");
}

const RecordedLoop* Fig7LoopR1() {
  static const absl::StatusOr<RecordedLoop> l = []() -> absl::StatusOr<RecordedLoop> {
    RawRulePredictor* r = CstrR1();
    if (r == nullptr) return absl::InternalError("no R1");
    return RecordClosedLoop(Fig("fig7"), r, CstrRawController());
  }();
  return Must(l, "fig7 loop with R1");
}

const FractalBuild* ColumnS() {
  static const absl::StatusOr<FractalBuild> s = []() -> absl::StatusOr<FractalBuild> {
    absl::StatusOr<IdentifiedData> d = IdentifyColumn(1500.0);
    if (!d.ok()) return d.status();
    return BuildFractal(*d, ColumnReduceOptions(), ColumnChiOptions());
  }();
  return Must(s, "column S");
}

absl::StatusOr<RecordedLoop> RecordFig14(MoveSolver solver) {
  const FractalBuild* s = ColumnS();
  if (s == nullptr) return absl::InternalError("no column S");
  Scenario sc = Fig("fig14");
  sc.noise_percent = 0.0;
  NmpcControllerOptions o = ColumnFractalController();
  o.nmpc.solver = solver;
  return RecordClosedLoop(sc, s->predictor.get(), o);
}

const RecordedLoop* Fig14LoopSqp() {
  static const absl::StatusOr<RecordedLoop> l = RecordFig14(MoveSolver::kSqp);
  return Must(l, "fig14 loop with S, SQP");
}

const RecordedLoop* Fig14Loop() {
  static const absl::StatusOr<RecordedLoop> l = RecordFig14(MoveSolver::kIpopt);
  const RecordedLoop* p = Must(l, "fig14 loop with S");
  if (p != nullptr) {
    static bool printed = false;
    if (!printed) {
      printed = true;
      std::fprintf(stderr, "fig14 (noise-free) loop with S: IAE x_D %.4g, x_B %.4g, rung-1 %d/%d\n",
                   p->result.outputs.at(0).iae, p->result.outputs.at(1).iae, p->stats.rung_count[0],
                   p->stats.moves);
    }
  }
  return p;
}

// ---- the replay ----

struct ReplayCounters {
  std::vector<double> times_us;
  std::vector<double> cpu_us;
  double iterations = 0.0;
  int max_iterations = 0;
  double function_evaluations = 0.0, gradient_evaluations = 0.0;
  int64_t calls = 0, full = 0, converged = 0;
};

// One OptimizeMove on window `i` (Reset at the start of each pass); false after a failure.
bool TimedCall(benchmark::State& state, Nmpc& nmpc, const NmpcOptions& options,
               const std::vector<NmpcRequest>& windows, size_t i, ReplayCounters* c) {
  if (i == 0) nmpc.Reset();
  const NmpcRequest& request = windows[i];
  const double c0 = ThreadCpuUs();
  const auto t0 = std::chrono::steady_clock::now();
  absl::StatusOr<NmpcResult> result = nmpc.OptimizeMove(request);
  const auto t1 = std::chrono::steady_clock::now();
  const double c1 = ThreadCpuUs();
  if (!result.ok()) {
    Fail(state, std::string(result.status().message()));
    return false;
  }
  const std::string bad = CheckMove(options, request, *result);
  if (!bad.empty()) {
    Fail(state, absl::StrCat("window ", i, ": ", bad));
    return false;
  }
  c->times_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  c->cpu_us.push_back(c1 - c0);
  const int its = result->full_solve.iterations + result->relaxed_solve.iterations;
  c->iterations += its;
  c->max_iterations = std::max(c->max_iterations, its);
  c->function_evaluations +=
      result->full_solve.function_evaluations + result->relaxed_solve.function_evaluations;
  c->gradient_evaluations +=
      result->full_solve.gradient_evaluations + result->relaxed_solve.gradient_evaluations;
  if (result->rung == Rung::kFullSolve) ++c->full;
  if (result->full_solve.termination == SolveTermination::kConverged) ++c->converged;
  ++c->calls;
  return true;
}

void Report(benchmark::State& state, const ReplayCounters& c, const std::string& prefix = "") {
  double sum = 0.0;
  for (double t : c.times_us) sum += t;
  const double n = static_cast<double>(std::max<int64_t>(1, c.calls));
  state.counters[prefix + "p50_us"] = Percentile(c.times_us, 0.50);
  state.counters[prefix + "p99_us"] = Percentile(c.times_us, 0.99);
  state.counters[prefix + "mean_us"] = sum / n;
  state.counters[prefix + "cpu_p50_us"] = Percentile(c.cpu_us, 0.50);
  state.counters[prefix + "cpu_p99_us"] = Percentile(c.cpu_us, 0.99);
  state.counters[prefix + "iterations"] = c.iterations / n;
  state.counters[prefix + "max_iterations"] = c.max_iterations;
  state.counters[prefix + "f_evals"] = c.function_evaluations / n;
  state.counters[prefix + "g_evals"] = c.gradient_evaluations / n;
  state.counters[prefix + "full_solve_fraction"] = static_cast<double>(c.full) / n;
  state.counters[prefix + "converged_fraction"] = static_cast<double>(c.converged) / n;
}

void Replay(benchmark::State& state, const Predictor& predictor, const NmpcOptions& options,
            const std::vector<NmpcRequest>& windows) {
  if (windows.empty()) return Fail(state, "no windows");
  absl::StatusOr<std::unique_ptr<Nmpc>> nmpc = Nmpc::Create(&predictor, options);
  if (!nmpc.ok()) return Fail(state, std::string(nmpc.status().message()));
  ReplayCounters c;
  size_t i = 0;
  for (auto _ : state) {
    if (!TimedCall(state, **nmpc, options, windows, i, &c)) return;
    i = (i + 1) % windows.size();
  }
  Report(state, c);
  state.counters["windows"] = static_cast<double>(windows.size());
}

// ---- Task A ----

void BM_Cstr(benchmark::State& state) {
  const bool fractal = state.range(0) == 0;
  const RecordedLoop* loop = fractal ? Fig7LoopS() : Fig7LoopR1();
  if (loop == nullptr) return Fail(state, "workload failed");
  const Predictor* p = fractal ? static_cast<const Predictor*>(CstrS()->predictor.get()) : CstrR1();
  Replay(state, *p, loop->options, loop->requests);
  state.counters["rules"] =
      fractal ? CstrS()->representatives : static_cast<double>(CstrR1()->rules().size());
  state.counters["loop_iae"] = loop->result.outputs.at(0).iae;
  state.SetLabel(fractal ? "S" : "R1");
}
BENCHMARK(BM_Cstr)->Arg(0)->Iterations(300)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Cstr)->Arg(1)->Iterations(100)->Unit(benchmark::kMillisecond);

// S with the SQP solver: on its own Fig. 7 loop (loop_iae is that loop's), and on the Ipopt
// loop's windows (BM_CstrSqp/1), the same windows BM_Cstr/0 times.
void BM_CstrSqp(benchmark::State& state) {
  const RecordedLoop* own = Fig7LoopSqp();
  const RecordedLoop* ipopt = Fig7LoopS();
  if (own == nullptr || ipopt == nullptr) return Fail(state, "workload failed");
  const RecordedLoop* windows = state.range(0) == 0 ? own : ipopt;
  Replay(state, *CstrS()->predictor, own->options, windows->requests);
  state.counters["rules"] = CstrS()->representatives;
  state.counters["loop_iae"] = own->result.outputs.at(0).iae;
  state.SetLabel(state.range(0) == 0 ? "S, sqp loop" : "S, ipopt loop's windows");
}
BENCHMARK(BM_CstrSqp)->Arg(0)->Arg(1)->Iterations(300)->Unit(benchmark::kMillisecond);

// SQP against Ipopt on the same windows, each from a cold start on a fresh Nmpc (no warm start,
// no screening), so that only the solvers differ: how often the SQP's merit is higher beyond
// 1e-6 relative (sqp_worse) or lower (sqp_better), the median and 90th-percentile merit ratio,
// the ratio of the merits summed over the windows (steady-state windows have merits near 0,
// where ratios say little), the largest move difference in K.
void BM_CstrSolverAgreement(benchmark::State& state) {
  const RecordedLoop* loop = Fig7LoopS();
  if (loop == nullptr) return Fail(state, "workload failed");
  NmpcOptions ipopt = loop->options;
  ipopt.screen_ramps = false;
  NmpcOptions sqp = ipopt;
  sqp.solver = MoveSolver::kSqp;
  std::vector<double> ratios;
  int worse = 0, better = 0;
  double sqp_sum = 0.0, ipopt_sum = 0.0;
  double max_move_difference = 0.0;
  for (auto _ : state) {
    for (const NmpcRequest& request : loop->requests) {
      auto a = Nmpc::Create(CstrS()->predictor.get(), ipopt);
      auto b = Nmpc::Create(CstrS()->predictor.get(), sqp);
      if (!a.ok() || !b.ok()) return Fail(state, "Nmpc::Create failed");
      absl::StatusOr<NmpcResult> ra = (*a)->OptimizeMove(request);
      absl::StatusOr<NmpcResult> rb = (*b)->OptimizeMove(request);
      if (!ra.ok() || !rb.ok()) return Fail(state, "OptimizeMove failed");
      const double ratio = rb->objective / std::max(1e-300, ra->objective);
      sqp_sum += rb->objective;
      ipopt_sum += ra->objective;
      ratios.push_back(ratio);
      if (ratio > 1.0 + 1e-6) ++worse;
      if (ratio < 1.0 - 1e-6) ++better;
      max_move_difference =
          std::max(max_move_difference, (rb->move - ra->move).cwiseAbs().maxCoeff());
    }
  }
  const double n = static_cast<double>(std::max<size_t>(1, ratios.size()));
  state.counters["sqp_worse"] = worse / n;
  state.counters["sqp_better"] = better / n;
  state.counters["median_merit_ratio"] = Percentile(ratios, 0.5);
  state.counters["p90_merit_ratio"] = Percentile(ratios, 0.9);
  state.counters["max_move_difference"] = max_move_difference;
  state.counters["merit_sum_ratio"] = sqp_sum / std::max(1e-300, ipopt_sum);
}
BENCHMARK(BM_CstrSolverAgreement)->Iterations(1)->Unit(benchmark::kMillisecond);

// S and R1 on the same windows, alternating call by call (the ratio docs/DESIGN.md §9 asks for).
void BM_CstrSideBySide(benchmark::State& state) {
  const RecordedLoop* loop = Fig7LoopS();
  const RecordedLoop* raw_loop = Fig7LoopR1();
  if (loop == nullptr || raw_loop == nullptr) return Fail(state, "workload failed");
  auto s = Nmpc::Create(CstrS()->predictor.get(), loop->options);
  auto r = Nmpc::Create(CstrR1(), raw_loop->options);
  if (!s.ok() || !r.ok()) return Fail(state, "Nmpc::Create failed");
  ReplayCounters cs, cr;
  size_t i = 0;
  for (auto _ : state) {
    if (!TimedCall(state, **s, loop->options, loop->requests, i, &cs)) return;
    if (!TimedCall(state, **r, raw_loop->options, loop->requests, i, &cr)) return;
    i = (i + 1) % loop->requests.size();
  }
  Report(state, cs, "S_");
  Report(state, cr, "R1_");
  state.counters["R1_over_S_p50"] =
      Percentile(cr.times_us, 0.5) / std::max(1e-9, Percentile(cs.times_us, 0.5));
  double ss = 0.0, sr = 0.0;
  for (double t : cs.times_us) ss += t;
  for (double t : cr.times_us) sr += t;
  state.counters["R1_over_S_mean"] = sr / std::max(1e-9, ss);
}
BENCHMARK(BM_CstrSideBySide)->Iterations(100)->Unit(benchmark::kMillisecond);

void BM_Column(benchmark::State& state) {
  const RecordedLoop* loop = Fig14Loop();
  if (loop == nullptr) return Fail(state, "workload failed");
  Replay(state, *ColumnS()->predictor, loop->options, loop->requests);
  state.counters["rules"] = ColumnS()->representatives;
  state.counters["loop_iae_xD"] = loop->result.outputs.at(0).iae;
  state.counters["loop_iae_xB"] = loop->result.outputs.at(1).iae;
  state.SetLabel("S");
}
BENCHMARK(BM_Column)->Iterations(400)->Unit(benchmark::kMillisecond);

void BM_ColumnSqp(benchmark::State& state) {
  const RecordedLoop* loop = Fig14LoopSqp();
  if (loop == nullptr) return Fail(state, "workload failed");
  Replay(state, *ColumnS()->predictor, loop->options, loop->requests);
  state.counters["rules"] = ColumnS()->representatives;
  state.counters["loop_iae_xD"] = loop->result.outputs.at(0).iae;
  state.counters["loop_iae_xB"] = loop->result.outputs.at(1).iae;
  state.SetLabel("S, sqp");
}
BENCHMARK(BM_ColumnSqp)->Iterations(400)->Unit(benchmark::kMillisecond);

// The solver tolerance as a lever: S on the Fig. 7 windows with tol = 10^−arg (acceptable_tol
// 100× looser, as the defaults 1e-8 / 1e-6).
// Also runs the closed loop with that tolerance (loop_iae).
void BM_CstrTolerance(benchmark::State& state) {
  const RecordedLoop* loop = Fig7LoopS();
  if (loop == nullptr) return Fail(state, "workload failed");
  NmpcOptions o = loop->options;
  o.tolerance = std::pow(10.0, -static_cast<double>(state.range(0)));
  o.acceptable_tolerance = 100.0 * o.tolerance;
  Replay(state, *CstrS()->predictor, o, loop->requests);
  NmpcControllerOptions co = CstrFractalController();
  co.nmpc.tolerance = o.tolerance;
  co.nmpc.acceptable_tolerance = o.acceptable_tolerance;
  absl::StatusOr<RecordedLoop> own = RecordClosedLoop(Fig("fig7"), CstrS()->predictor.get(), co);
  if (!own.ok()) return Fail(state, std::string(own.status().message()));
  state.counters["loop_iae"] = own->result.outputs.at(0).iae;
}

// One Predict on each Fig. 7 window (plan: u_{k−1} held over N0 = 10), without (arg 0) and with
// (arg 1) the Jacobian: the predictor's share of an OptimizeMove is f_evals · t(0) +
// g_evals · t(1).
void BM_Predict(benchmark::State& state, bool fractal) {
  const RecordedLoop* loop = Fig7LoopS();
  if (loop == nullptr || CstrR1() == nullptr) return Fail(state, "workload failed");
  const Predictor& p = fractal ? static_cast<const Predictor&>(*CstrS()->predictor) : *CstrR1();
  const bool jac = state.range(0) == 1;
  size_t i = 0;
  Eigen::MatrixXd y, j;
  for (auto _ : state) {
    const NmpcRequest& w = loop->requests[i];
    const Eigen::MatrixXd plan = w.last_input.replicate(1, 10);
    const absl::Status st = p.Predict(w.history, plan, &y, jac ? &j : nullptr, nullptr);
    if (!st.ok() || !y.allFinite()) return Fail(state, "Predict failed");
    benchmark::DoNotOptimize(y.data());
    i = (i + 1) % loop->requests.size();
  }
}
BENCHMARK_CAPTURE(BM_Predict, S, true)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_Predict, R1, false)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CstrTolerance)->Arg(8)->Arg(6)->Arg(4)->Iterations(200)->Unit(benchmark::kMillisecond);

// Counts the predictions one OptimizeMove asks for and how many repeat a plan already evaluated
// in the same call (with the Jacobian if it was asked for): what a bigger evaluation cache in the
// Ipopt adapter could save.
class CountingPredictor final : public ForwardingPredictor {
 public:
  explicit CountingPredictor(const Predictor* inner) : ForwardingPredictor(inner) {}
  absl::Status Predict(const History& history, const Eigen::MatrixXd& plan,
                       Eigen::MatrixXd* prediction, Eigen::MatrixXd* jacobian,
                       PredictionQuality* quality) const override {
    const std::vector<double> key(plan.data(), plan.data() + plan.size());
    bool seen = false;
    for (const auto& [k, with_jac] : seen_) {
      if (k == key && (with_jac || jacobian == nullptr)) seen = true;
    }
    ++(jacobian != nullptr ? calls_jac_ : calls_);
    if (seen) ++(jacobian != nullptr ? repeats_jac_ : repeats_);
    seen_.emplace_back(key, jacobian != nullptr);
    return ForwardingPredictor::Predict(history, plan, prediction, jacobian, quality);
  }
  void NewCall() const { seen_.clear(); }
  mutable int64_t calls_ = 0, calls_jac_ = 0, repeats_ = 0, repeats_jac_ = 0;

 private:
  mutable std::vector<std::pair<std::vector<double>, bool>> seen_;
};

void BM_EvaluationProbe(benchmark::State& state) {
  const RecordedLoop* loop = Fig7LoopS();
  if (loop == nullptr) return Fail(state, "workload failed");
  CountingPredictor counting(CstrS()->predictor.get());
  absl::StatusOr<std::unique_ptr<Nmpc>> nmpc = Nmpc::Create(&counting, loop->options);
  if (!nmpc.ok()) return Fail(state, std::string(nmpc.status().message()));
  size_t i = 0;
  int64_t calls = 0;
  for (auto _ : state) {
    if (i == 0) (*nmpc)->Reset();
    counting.NewCall();
    absl::StatusOr<NmpcResult> r = (*nmpc)->OptimizeMove(loop->requests[i]);
    if (!r.ok()) return Fail(state, std::string(r.status().message()));
    ++calls;
    i = (i + 1) % loop->requests.size();
  }
  const double n = static_cast<double>(std::max<int64_t>(1, calls));
  state.counters["predict"] = static_cast<double>(counting.calls_) / n;
  state.counters["predict_jac"] = static_cast<double>(counting.calls_jac_) / n;
  state.counters["repeat"] = static_cast<double>(counting.repeats_) / n;
  state.counters["repeat_jac"] = static_cast<double>(counting.repeats_jac_) / n;
}
BENCHMARK(BM_EvaluationProbe)->Iterations(100)->Unit(benchmark::kMillisecond);

// ---- Task C: scaling ----

void BM_ScalingN0(benchmark::State& state) {
  const RecordedLoop* loop = Fig7LoopS();
  if (loop == nullptr) return Fail(state, "workload failed");
  NmpcOptions o = loop->options;
  o.horizon = static_cast<int>(state.range(0));
  o.control_horizon = std::min(3, o.horizon);
  std::vector<NmpcRequest> windows = loop->requests;
  for (NmpcRequest& w : windows) {
    const Eigen::MatrixXd held = w.setpoint.col(0);  // fig7's set point is constant
    w.setpoint = held;
  }
  Replay(state, *CstrS()->predictor, o, windows);
}
BENCHMARK(BM_ScalingN0)
    ->Arg(5)
    ->Arg(10)
    ->Arg(20)
    ->Arg(40)
    ->Iterations(200)
    ->Unit(benchmark::kMillisecond);

// S with about `target` representatives from a 12 000-sample identification: ε by bisection
// (log scale) on |S|.
const FractalBuild* SizedS(int target) {
  static std::map<int, absl::StatusOr<FractalBuild>> cache;
  auto it = cache.find(target);
  if (it == cache.end()) {
    static const absl::StatusOr<IdentifiedData> data = IdentifyCstr(12000);
    absl::StatusOr<FractalBuild> built = absl::InternalError("no data");
    if (data.ok()) {
      IncrementalLayout layout;
      absl::StatusOr<IncrementalRules> rules = ExtractIncrementalRules(data->segments, layout);
      if (rules.ok()) {
        double lo = std::log(1e-5), hi = std::log(0.95), best_eps = 0.05;
        int best_size = -1;
        for (int step = 0; step < 24; ++step) {
          const double mid = 0.5 * (lo + hi);
          FractalOptions f = testing::CstrReduceOptions();
          f.epsilon = std::exp(mid);
          absl::StatusOr<FractalRuleSet> s = ReduceRules(*rules, f);
          if (!s.ok()) break;
          if (best_size < 0 || std::abs(std::log(s->size() / static_cast<double>(target))) <
                                   std::abs(std::log(best_size / static_cast<double>(target)))) {
            best_size = s->size();
            best_eps = f.epsilon;
          }
          if (s->size() > target) {
            lo = mid;
          } else {
            hi = mid;
          }
        }
        FractalOptions f = testing::CstrReduceOptions();
        f.epsilon = best_eps;
        built = BuildFractal(*data, f, testing::CstrChiOptions());
        if (built.ok()) {
          std::fprintf(stderr, "|S| target %d: eps %.3g -> |S| = %d of |R| = %d\n", target,
                       best_eps, built->representatives, built->rules);
        }
      } else {
        built = rules.status();
      }
    } else {
      built = data.status();
    }
    it = cache.emplace(target, std::move(built)).first;
  }
  return Must(it->second, "sized S");
}

void BM_ScalingS(benchmark::State& state) {
  const RecordedLoop* loop = Fig7LoopS();
  const FractalBuild* s = SizedS(static_cast<int>(state.range(0)));
  if (loop == nullptr || s == nullptr) return Fail(state, "workload failed");
  Replay(state, *s->predictor, loop->options, loop->requests);
  state.counters["rules"] = s->representatives;
}
BENCHMARK(BM_ScalingS)
    ->Arg(10)
    ->Arg(100)
    ->Arg(1000)
    ->Arg(10000)
    ->Iterations(100)
    ->Unit(benchmark::kMillisecond);

// LTI k×k: A_0 = 0.8 I + 0.02 (off-diagonal), B_0 = 0.5 I + 0.1 (off-diagonal), B_1 = 0.1 I;
// u ∈ [−1, 1], |Δu| ≤ 0.2, R = 0.01; its own closed loop (plant = model), the set point
// switching every 20 samples between two vectors of alternating sign.
struct LtiWorkload {
  std::unique_ptr<LinearPredictor> plant;
  NmpcOptions options;
  std::vector<NmpcRequest> windows;
};

const LtiWorkload* Lti(int k) {
  static std::map<int, std::unique_ptr<LtiWorkload>> cache;
  auto it = cache.find(k);
  if (it != cache.end()) return it->second.get();
  auto w = std::make_unique<LtiWorkload>();
  const Eigen::MatrixXd off = Eigen::MatrixXd::Ones(k, k) - Eigen::MatrixXd::Identity(k, k);
  Eigen::MatrixXd a0 = 0.8 * Eigen::MatrixXd::Identity(k, k) + 0.02 * off;
  Eigen::MatrixXd b0 = 0.5 * Eigen::MatrixXd::Identity(k, k) + 0.1 * off;
  Eigen::MatrixXd b1 = 0.1 * Eigen::MatrixXd::Identity(k, k);
  absl::StatusOr<LinearPredictor> p = LinearPredictor::Create({a0}, {b0, b1});
  if (!p.ok()) return nullptr;
  w->plant = std::make_unique<LinearPredictor>(*p);
  NmpcOptions& o = w->options;
  o.horizon = 10;
  o.control_horizon = 3;
  o.move_weight = Eigen::VectorXd::Constant(k, 0.01);
  o.u_min = Eigen::VectorXd::Constant(k, -1.0);
  o.u_max = Eigen::VectorXd::Constant(k, 1.0);
  o.du_max = Eigen::VectorXd::Constant(k, 0.2);
  absl::StatusOr<std::unique_ptr<Nmpc>> nmpc = Nmpc::Create(w->plant.get(), o);
  if (!nmpc.ok()) return nullptr;
  History h;
  h.y = Eigen::MatrixXd::Zero(k, 1);
  h.u = Eigen::MatrixXd::Zero(k, 1);
  for (int t = 0; t < 100; ++t) {
    Eigen::VectorXd sp(k);
    for (int r = 0; r < k; ++r) sp[r] = ((r + t / 20) % 2 == 0 ? 1.0 : -0.5);
    NmpcRequest req;
    req.history = h;
    req.setpoint = sp;
    req.last_input = h.u.col(0);
    absl::StatusOr<NmpcResult> res = (*nmpc)->OptimizeMove(req);
    if (!res.ok()) return nullptr;
    w->windows.push_back(req);
    const Eigen::VectorXd y = w->plant->Step(h, res->move);
    h.y.col(0) = y;
    h.u.col(0) = res->move;
  }
  return cache.emplace(k, std::move(w)).first->second.get();
}

void BM_ScalingSize(benchmark::State& state) {
  const LtiWorkload* w = Lti(static_cast<int>(state.range(0)));
  if (w == nullptr) return Fail(state, "LTI workload failed");
  Replay(state, *w->plant, w->options, w->windows);
  state.SetLabel(absl::StrCat("LTI ", state.range(0), "x", state.range(0)));
}
BENCHMARK(BM_ScalingSize)->Arg(1)->Arg(2)->Arg(4)->Iterations(300)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace fmpc

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  if (fmpc::g_failed) {
    std::fprintf(stderr, "fmpc_optimize_move_bench: a benchmark failed its answer check\n");
    return 1;
  }
  return 0;
}
