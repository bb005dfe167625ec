// Validation of a model build on data it was not fitted on.
//
// The newest `holdout_fraction` of the usable grid rows is held out of the fit (segments are
// split at a row boundary; a held-out piece shorter than a window plus one step goes back to the
// fit). Every predictor a build makes — the rule model, the ARX baseline, and, when the caller
// gives one, the version being replaced — is then scored on the held-out segments with the
// measured inputs, per output, in engineering units:
//   one-step   RMSE of ŷ_{k+1|k} over every window of the held-out data;
//   horizon    RMSE of ŷ_{k+N0|k}, N0 = ValidationOptions::horizon, over every window that has
//              N0 measured steps after it (the error the NMPC's horizon ends with);
//   free run   RMSE of the simulation from the first window of each held-out segment to its
//              end, the model's own predictions fed back (chained in calls of at most
//              max_call_horizon steps), the measured inputs driving it.
// Windows are subsampled evenly to at most kMaxScoredWindows per measure, so a long hold-out
// costs a bounded time. A prediction that fails or stops being finite scores +∞.
//
// Thread-safety: free functions.
#ifndef FMPC_CORE_MODEL_VALIDATION_H_
#define FMPC_CORE_MODEL_VALIDATION_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "core/nmpc/predictor.h"
#include "core/rules/model_spec.h"
#include "core/timeseries/time_grid.h"

namespace fmpc {

inline constexpr int kMaxScoredWindows = 2000;

struct ValidationOptions {
  // Share of the usable grid rows, the newest, held out of the fit, in [0, 0.9]. 0: nothing is
  // held out and nothing is scored.
  double holdout_fraction = 0.2;
  // N0 of the horizon error, in [1, 1000].
  int horizon = 10;
  // Longest plan one Predict call of the scored predictors accepts, >= 1.
  int max_call_horizon = 200;

  absl::Status Validate() const;  // INVALID_ARGUMENT naming the field
};

// RMSE of one output, engineering units (NaN: not measured, +∞: the predictor failed).
struct OutputErrors {
  double one_step = 0.0;
  double horizon = 0.0;
  double free_run = 0.0;
};

struct PredictorScore {
  std::vector<OutputErrors> outputs;  // per output, model order
  // The worst output's errors in % of its span: the numbers a gate compares.
  OutputErrors worst_pct;
};

struct ValidationReport {
  // False when nothing was scored; `note` says why ("holdout_fraction is 0", "too little data").
  bool validated = false;
  std::string note;
  int64_t fit_rows = 0;
  int64_t holdout_rows = 0;
  int64_t holdout_from_us = 0;  // first held-out grid instant
  int horizon = 0;              // N0 used
  PredictorScore model;         // the definition's predictor
  PredictorScore arx;           // the ARX baseline
  bool has_active = false;      // whether the caller gave the version being replaced ...
  PredictorScore active;        // ... and its score on the same held-out data
};

// Whether a validated build may replace the active version: its free-run and horizon errors
// (worst output, % of span) must be at most (1 + margin) × the ARX baseline's and the active
// version's. A measure that is NaN on the reference's side is not compared; a candidate whose
// horizon error is NaN (no held-out run long enough for it) does not pass; an unvalidated build
// passes (nothing says it is worse) and the report's note says why it was not scored.
// Differences below this (% of span) are rounding, not a worse model: two exact fits of the
// same linear plant differ by about 1e-12 % and must not refuse each other.
inline constexpr double kGateFloorPct = 1e-6;
struct GateVerdict {
  bool pass = true;
  std::string reason;  // when it does not pass: "free-run RMSE 4.1 % of span, ARX 2.3 %"
};
GateVerdict JudgeActivation(const ValidationReport& report, double margin);

struct HoldoutSplit {
  std::vector<AlignedSegment> fit;
  std::vector<AlignedSegment> held_out;
};

// Splits the newest `fraction` of the rows off; held-out pieces shorter than `min_rows` stay in
// the fit. Segments must be in time order.
HoldoutSplit SplitHoldout(std::vector<AlignedSegment> segments, double fraction, int64_t min_rows);

// Scores `predictor` on `held_out` (columns: outputs, then inputs; engineering units).
PredictorScore ScorePredictor(const Predictor& predictor, std::span<const AlignedSegment> held_out,
                              const ModelSpec& spec, const ValidationOptions& options);

}  // namespace fmpc

#endif  // FMPC_CORE_MODEL_VALIDATION_H_
