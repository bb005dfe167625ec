// The fractal operator S = τ{R} (Algorithm 1, eq. 10, Definition 3; docs/DESIGN.md §4).
//
// Two rules are similar when one is a scaled copy of the other within ε (FractalOptions): the
// sine of their angle is at most ε. Of two similar rules the larger-norm one is kept (better
// signal to noise) and records the count and the scale M of the one removed.
//
// Algorithm: inside each group (control pattern and/or context band, see FractalOptions) the
// non-quiescent rules are sorted by decreasing norm, ties broken lexicographically on X. Each
// rule in that order that no earlier representative absorbed becomes a representative and
// absorbs every not yet absorbed rule inside its cone (a radius query on unit directions in a
// k-d tree; both signs unless positive_scale_only). This is exactly the greedy pass "keep a rule
// unless an earlier kept rule is similar to it", so:
//   - order-independent: S does not depend on the order of R (up to exact duplicates, which are
//     interchangeable);
//   - idempotent: representatives are pairwise dissimilar, so τ{S.AsRules()} has the same
//     representatives as S;
//   - Property 1: the R2 rules of y_{k+1} = α y_k are all parallel and reduce to one rule
//     (plus quiescent ones).
// Quiescent rules are clustered the same way, unscaled, with radius η.
// Cost O(|R| log |R|) for the sort and the trees plus the cone queries of the representatives.
//
// Thread-safety: a pure function.
#ifndef FMPC_CORE_FRACTAL_FRACTAL_REDUCER_H_
#define FMPC_CORE_FRACTAL_FRACTAL_REDUCER_H_

#include <cstdint>
#include <limits>
#include <string>

#include "absl/status/statusor.h"
#include "core/fractal/fractal_options.h"
#include "core/fractal/fractal_rule_set.h"
#include "core/fractal/incremental_rules.h"

namespace fmpc {

// What τ reports beside S. τ is a finite pass that always completes once its input is valid,
// so there is no termination code: failures are the Status of ReduceRules.
struct ReductionSummary {
  int64_t rules_in = 0;                   // |R|
  int64_t representatives = 0;            // |S|
  int64_t quiescent_rules = 0;            // rules of R that were quiescent
  int64_t quiescent_representatives = 0;  // of |S|
  int64_t groups = 0;
  double seconds = 0.0;  // wall time
  // Overall D of eq. 12 (fractal_dimension.h); computed only when options.keep_scales is false
  // (otherwise call ComputeFractalDimension on S), NaN if undefined or not computed.
  double dimension = std::numeric_limits<double>::quiet_NaN();
  std::string message;  // one human-readable line
};

// S = τ{R}. Errors (INVALID_ARGUMENT, naming the field): invalid options; an empty rule set
// ("rules: empty"); rules.x / u_level / y_level sizes that disagree with rules.layout; NaN or
// Inf in the rules. `summary` may be null.
absl::StatusOr<FractalRuleSet> ReduceRules(const IncrementalRules& rules,
                                           const FractalOptions& options,
                                           ReductionSummary* summary = nullptr);

}  // namespace fmpc

#endif  // FMPC_CORE_FRACTAL_FRACTAL_REDUCER_H_
