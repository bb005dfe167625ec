// Workloads for the in-process OptimizeMove benchmarks (the benchmarks and the scaling tables):
// the rule predictors of the Fig. 7 closed-loop test, a column identification model, and the
// NmpcRequests of a real closed-loop run, so that a benchmark times fmpc::Nmpc::OptimizeMove on
// the windows the controller actually saw.
//
// CSTR (Fig. 7, tests/plants/closed_loop_nmpc_test.cc): rules from one APRBS run through the
// `ident_cstr` scenario at A_i = 1.00, re-centred at T_i = 420 K, ±15 K, 4000 samples; S joint
// ε 0.05, η 1e-4, χ local_linear, context width 0.1, filter 0.78, K 16; N0 = 10, Nc = 3,
// R = 1e-9, no bias (S) / R = 1e-7, eq. 7 bias (R1). Time budget 60 s instead of the test's 2 s,
// so that a loaded machine's wall clock does not cut solves (the loops are then reproducible).
//
// Column (Fig. 14's 2×2 pairing x_D ↔ L, x_B ↔ V; noise-free): S from the `ident_column`
// scenario's first segment (x_F = 0.3, APRBS ±3 % on L and V, 1500 min), joint, χ local_linear
// without a context; N0 = 10, Nc = 3.
//
// Units: engineering units outside (the predictors scale by the plant's tag ranges).
// Thread-safety: none needed (one benchmark thread).
#ifndef FMPC_BENCH_PLANTS_NMPC_WORKLOADS_H_
#define FMPC_BENCH_PLANTS_NMPC_WORKLOADS_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/fractal/fractal_options.h"
#include "core/fractal/fractal_predictor.h"
#include "core/fractal/incremental_rules.h"
#include "core/nmpc/nmpc.h"
#include "core/rules/model_spec.h"
#include "core/rules/raw_rule_predictor.h"
#include "plants/closed_loop.h"
#include "plants/nmpc_controller.h"
#include "plants/scenario.h"

namespace fmpc {

// Scaled identification data of a plant, scaled by the ranges of its spec.
struct IdentifiedData {
  std::vector<ScaledSegment> segments;
  ModelSpec spec;  // tags, ranges, Ts, n = m = 3 (for R1)
};

// The CSTR identification of the Fig. 7 test (center 420 K, ±15 K, `samples` samples).
absl::StatusOr<IdentifiedData> IdentifyCstr(int samples = 4000);
// The column identification: the first segment of `ident_column` (x_F = 0.3), `minutes` long.
absl::StatusOr<IdentifiedData> IdentifyColumn(double minutes = 1500.0);

struct FractalBuild {
  std::unique_ptr<FractalRulePredictor> predictor;
  int rules = 0;            // |R|
  int representatives = 0;  // |S|
};

// S from the data: `reduce` (mode, ε, η) and χ `chi`, layout n = m = 3.
absl::StatusOr<FractalBuild> BuildFractal(const IdentifiedData& data, const FractalOptions& reduce,
                                          const ChiOptions& chi);
// Raw R1 from the same data with the given t-norm (β derived from the data unless given).
absl::StatusOr<std::unique_ptr<RawRulePredictor>> BuildRaw(const IdentifiedData& data, TNorm t_norm,
                                                           double beta = 0.0);

// The Fig. 7 test's tunings (BestFractalTuning / RawRuleNmpc); its S and χ are
// testing::CstrReduceOptions and testing::CstrChiOptions (testing/cstr_fractal_tuning.h).
NmpcControllerOptions CstrFractalController();  // with ramp screening, as the test
NmpcControllerOptions CstrRawController();
FractalOptions ColumnReduceOptions();
ChiOptions ColumnChiOptions();
NmpcControllerOptions ColumnFractalController();

// One closed-loop run with every NmpcRequest the NMPC was asked, and the options it ran with
// (bounds filled from the plant and screen_ramps set as NmpcController::Reset does, so a replay
// on a fresh Nmpc runs exactly the controller's OptimizeMove, ramp screening included).
struct RecordedLoop {
  std::vector<NmpcRequest> requests;
  NmpcOptions options;
  ClosedLoopResult result;
  NmpcControllerStats stats;
  // Wall time of each NmpcController::Move (Observe + OptimizeMove + screening), µs.
  std::vector<double> move_us;
  std::vector<double> move_cpu_us;  // the same calls' thread CPU time, µs
};

// Runs `scenario` with an NmpcController over `predictor` and records its requests. Requires
// the predictor's ny/nu to equal the scenario's pairing.
absl::StatusOr<RecordedLoop> RecordClosedLoop(const Scenario& scenario, Predictor* predictor,
                                              NmpcControllerOptions options);

// Checks one answer: finite move inside [u_min, u_max] and within du_max of request.last_input
// (1e-9 relative slack). Returns an empty string if fine, else what is wrong.
std::string CheckMove(const NmpcOptions& options, const NmpcRequest& request,
                      const NmpcResult& result);

// p in [0, 1], linear interpolation between order statistics; 0 for an empty v.
double Percentile(std::vector<double> v, double p);
// CPU time of the calling thread (CLOCK_THREAD_CPUTIME_ID), µs.
double ThreadCpuUs();

}  // namespace fmpc

#endif  // FMPC_BENCH_PLANTS_NMPC_WORKLOADS_H_
