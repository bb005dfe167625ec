// Whether a predicted trajectory stays where the model can be trusted: inside each output's
// engineering range widened by kRangeMargin of its span on both sides, and finite. A model
// built from data inside the range has no support far outside it, so a prediction that leaves
// the band is flagged to the user and never acted on: the server solves the move on the version's
// ARX instead when that plan stays inside the band, and otherwise holds the last input, unless the
// output is outside the band whatever is done and the plan strays less than holding would.
//
// Thread-safety: free functions.
#ifndef FMPC_CORE_MODEL_OUTPUT_RANGE_H_
#define FMPC_CORE_MODEL_OUTPUT_RANGE_H_

#include <Eigen/Core>
#include <string>

#include "core/rules/model_spec.h"

namespace fmpc {

inline constexpr double kRangeMargin = 0.1;

struct RangeViolation {
  int steps = 0;        // predicted steps (columns) with any output outside the band
  int first_step = -1;  // 0-based column of the first one
  int output = -1;      // the first offending output there
  double value = 0.0;   // its predicted value, engineering units
  // Σ over steps and outputs of the distance outside the band, in spans (∞ if a value is not
  // finite): which of two trajectories strays less.
  double excursion = 0.0;

  // "R = 0.61 at step 3, outside [0.384, 0.576]" (empty when steps is 0).
  std::string Describe(const ModelSpec& spec) const;
};

// `prediction` is ny × N (engineering units, ŷ_{k+1} … ŷ_{k+N}); an empty matrix has no
// violation.
RangeViolation CheckOutputRange(const Eigen::MatrixXd& prediction, const ModelSpec& spec);

}  // namespace fmpc

#endif  // FMPC_CORE_MODEL_OUTPUT_RANGE_H_
