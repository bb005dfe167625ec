#include "core/nmpc/predictor.h"

#include <cmath>
#include <limits>
#include <string>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"

namespace fmpc {
namespace {

// INVALID_ARGUMENT naming the first non-finite element, e.g. "plan(0, 2): must be finite".
absl::Status CheckFinite(const char* name, const Eigen::MatrixXd& x) {
  for (Eigen::Index c = 0; c < x.cols(); ++c) {
    for (Eigen::Index r = 0; r < x.rows(); ++r) {
      if (!std::isfinite(x(r, c))) {
        return absl::InvalidArgumentError(
            absl::StrCat(name, "(", r, ", ", c, "): must be finite, got ", x(r, c)));
      }
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status CheckHistory(const Predictor& p, const History& history) {
  const int ny = p.ny(), nu = p.nu(), n = p.output_order(), m = p.input_order();
  if (history.y.rows() != ny || history.y.cols() != n + 1) {
    return absl::InvalidArgumentError(absl::StrCat("history.y: must be ", ny, " × ", n + 1,
                                                   " (ny × (n+1)), got ", history.y.rows(), " × ",
                                                   history.y.cols()));
  }
  // With m = 0 there is no past input to hold, so an empty matrix of any height will do.
  if (history.u.cols() != m || (m > 0 && history.u.rows() != nu)) {
    return absl::InvalidArgumentError(absl::StrCat("history.u: must be ", nu, " × ", m,
                                                   " (nu × m), got ", history.u.rows(), " × ",
                                                   history.u.cols()));
  }
  FMPC_RETURN_IF_ERROR(CheckFinite("history.y", history.y));
  return CheckFinite("history.u", history.u);
}

absl::Status CheckPredictorArguments(const Predictor& p, const History& history,
                                     const Eigen::MatrixXd& plan, int max_horizon) {
  FMPC_RETURN_IF_ERROR(CheckHistory(p, history));
  const int nu = p.nu();
  if (plan.rows() != nu || plan.cols() < 1 || plan.cols() > max_horizon) {
    const std::string steps = max_horizon == std::numeric_limits<int>::max()
                                  ? std::string("N >= 1")
                                  : absl::StrCat("N in [1, ", max_horizon, "]");
    return absl::InvalidArgumentError(absl::StrCat("plan: must be ", nu, " × N with ", steps,
                                                   ", got ", plan.rows(), " × ", plan.cols()));
  }
  return CheckFinite("plan", plan);
}

}  // namespace fmpc
