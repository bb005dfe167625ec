// Orders from the data: the dead time of every input and the ARX orders n, m that predict the
// held-out part best.
//
// A model whose input order m is shorter than the plant's dead time cannot see the input that
// moves the next output: its windows hold only inputs that have not yet arrived, and whatever it
// learns about the input is wrong. So the orders a model is created with come from the data
// unless the user gives them:
//
//   1. Hold out the newest `holdout_fraction` of the rows (SplitHoldout, validation.h).
//   2. Dead time of input j, samples: the least-squares model
//      y_{k+1} = A_0 y_k + A_1 y_{k−1} + Σ_i Σ_{l=0..L} B_{i,l} u_{i,k−l} + c, L = max_delay + 2,
//      is fitted on the fit part and scored by its one-step RMSE on the held-out part, then
//      refitted without input j's leading lags 0 … d−1 for d = 1, 2, …. An output sees input j
//      when the full model beats the one without input j by kDelaySignificance; the dead time is
//      the largest d whose fit keeps, on every output that sees the input, all but kDelayLoss of
//      what the input adds (0 when no output sees it: the input did not move enough to tell;
//      0 too when dropping leading lags predicts clearly better, by kDelayLoss: the linear fit
//      is then too poor on these data to read a dead time from).
//      Lags of an input held in steps are correlated, so a single-lag fit would find the lag of
//      the largest response rather than the first; dropping leading lags from the joint fit
//      finds the first.
//   3. Orders: ARX(n, m) for n in [1, max_output_order] and m from max_j d_j (at least 1) to
//      max_j d_j + extra_input_lags, scored like the build's validation (free-run and N0-step
//      RMSE of the worst output, % of span). The choice is the smallest n + m whose score —
//      max(free run, N0-step) — is within kOrdersTolerance of the best: a longer window that
//      predicts no better only costs the rule model dimensions.
//
// The dead time is folded into m (the rules' antecedent holds u_k … u_{k−m}), so m ≥ every
// input's dead time.
//
// Thread-safety: free functions.
#ifndef FMPC_CORE_MODEL_ORDERS_H_
#define FMPC_CORE_MODEL_ORDERS_H_

#include <cstdint>
#include <span>
#include <vector>

#include "absl/status/statusor.h"
#include "core/rules/model_spec.h"
#include "core/timeseries/time_grid.h"

namespace fmpc {

// Relative horizon-RMSE gain over the input-free model that counts as "the output sees the input".
inline constexpr double kDelaySignificance = 0.05;
// Share of input j's one-step gain that dropping its leading lags may lose and still be dead time.
inline constexpr double kDelayLoss = 0.1;
// Relative score within which a smaller (n, m) is preferred to the best.
inline constexpr double kOrdersTolerance = 0.02;

struct OrdersOptions {
  double holdout_fraction = 0.2;  // in (0, 0.9]
  int horizon = 10;               // N0 of the scores, >= 1
  int max_delay = 20;             // longest dead time looked for, samples, in [0, 20]
  int max_output_order = 3;       // n tried from 1 to this, in [1, 20]
  int extra_input_lags = 2;       // m tried from the dead time to the dead time + this, in [0, 10]
};

struct OrdersCandidate {
  int output_order = 0;
  int input_order = 0;
  double free_run_pct = 0.0;  // worst output, % of span (+∞: diverged)
  double horizon_pct = 0.0;
};

struct OrdersChoice {
  int output_order = 0;
  int input_order = 0;
  std::vector<int> input_delay;  // per input, samples; m ≥ each
  std::vector<OrdersCandidate> candidates;
  int64_t fit_rows = 0;
  int64_t holdout_rows = 0;
};

// `spec` gives the tags, ranges and Ts (its orders are ignored); the segments' columns are its
// outputs then inputs, engineering units, in time order. FAILED_PRECONDITION ("history: ...")
// when the data are too short to hold out a part and fit on the rest; INVALID_ARGUMENT naming
// the option.
absl::StatusOr<OrdersChoice> ChooseOrders(const ModelSpec& spec,
                                          std::span<const AlignedSegment> segments,
                                          const OrdersOptions& options = {});

}  // namespace fmpc

#endif  // FMPC_CORE_MODEL_ORDERS_H_
