// Tuning PID/PI loops by minimizing a closed-loop cost (e.g. the IAE of a scenario) with a
// derivative-free Nelder–Mead search.
//
// The search runs in log space over |Kc|, τI and (for PID loops) τD of every loop at once, so
// steps are relative and signs never flip: the sign of each Kc and each loop's N are kept
// from the initial tuning, and a PI loop stays PI. The objective is supplied by the caller (the
// plants/ runner simulates the scenario); an objective error or a non-finite cost counts as
// +∞, so unstable trial tunings are simply rejected.
//
// Options in, summary out: bad options are a Status; the summary always holds the best tuning
// found (never worse than the initial one).
#ifndef FMPC_CORE_PID_TUNER_H_
#define FMPC_CORE_PID_TUNER_H_

#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "core/pid/pid.h"

namespace fmpc {

using LoopCost = std::function<absl::StatusOr<double>(const std::vector<PidTuning>&)>;

struct TunerOptions {
  int max_evaluations = 200;
  // Initial simplex: each log-parameter displaced by this much (0.5 ≈ ×1.65).
  double initial_log_step = 0.5;
  // Converged when the simplex's cost spread is below this relative tolerance …
  double cost_tolerance = 1e-4;
  // … and its log-parameters span less than this.
  double parameter_tolerance = 1e-3;
  absl::Status Validate() const;
};

struct TunerSummary {
  enum class Termination {
    kConverged,        // the simplex collapsed: best is a local minimum, usable
    kEvaluationLimit,  // max_evaluations reached: best is the best seen, usable
    kFailed,           // the initial tuning has an infinite cost: best = initial, not tuned
  };
  Termination termination = Termination::kFailed;
  std::string message;
  int evaluations = 0;
  double initial_cost = 0.0;
  double best_cost = 0.0;
  std::vector<PidTuning> best;
  double wall_seconds = 0.0;
};

// INVALID_ARGUMENT for empty or invalid initial tunings, bad options or a null cost.
absl::StatusOr<TunerSummary> TuneLoops(const std::vector<PidTuning>& initial, const LoopCost& cost,
                                       const TunerOptions& options = {});

}  // namespace fmpc

#endif  // FMPC_CORE_PID_TUNER_H_
