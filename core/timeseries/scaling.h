// Engineering ranges and the scaling every rule works in (docs/DESIGN.md §3).
//
// Each tag has an engineering range [lo, hi] in the tag's own units. All rule math works on the
// scaled value s = (v − lo)/(hi − lo), so that s ∈ [0, 1] inside the range and every tolerance
// (α, β, q, ε, η) is dimensionless. Values outside the range are allowed and simply map outside
// [0, 1]: the range fixes the units, it is not a clamp.
//
// Scale/Unscale are templated on the scalar so that the rule predictors can run them on
// fmpc::Jet; they assume a validated range (hi > lo, both finite).
//
// Thread-safety: free functions and a value type.
#ifndef FMPC_CORE_TIMESERIES_SCALING_H_
#define FMPC_CORE_TIMESERIES_SCALING_H_

#include <Eigen/Core>
#include <span>
#include <string_view>

#include "absl/status/status.h"

namespace fmpc {

struct EngineeringRange {
  double lo = 0.0;  // engineering units of the tag
  double hi = 1.0;  // engineering units of the tag, hi > lo

  double span() const { return hi - lo; }
};

// OK when lo and hi are finite and hi > lo. INVALID_ARGUMENT otherwise, naming the tag:
// "range[TI-101]: hi must be greater than lo, got lo=5 hi=5".
absl::Status ValidateRange(std::string_view tag, const EngineeringRange& range);

// (v − lo)/(hi − lo). Engineering units in, dimensionless out.
template <typename T>
T Scale(const T& v, const EngineeringRange& r) {
  return (v - r.lo) / (r.hi - r.lo);
}

// lo + s (hi − lo). Dimensionless in, engineering units out.
template <typename T>
T Unscale(const T& s, const EngineeringRange& r) {
  return r.lo + s * (r.hi - r.lo);
}

// Scales column c of `values` (rows = samples, columns = tags) by ranges[c], or row r of a
// tags × samples matrix for the *Rows variants. Sizes must match (asserted).
Eigen::MatrixXd ScaleColumns(const Eigen::MatrixXd& values,
                             std::span<const EngineeringRange> ranges);
Eigen::MatrixXd UnscaleColumns(const Eigen::MatrixXd& values,
                               std::span<const EngineeringRange> ranges);
Eigen::MatrixXd ScaleRows(const Eigen::MatrixXd& values, std::span<const EngineeringRange> ranges);
Eigen::MatrixXd UnscaleRows(const Eigen::MatrixXd& values,
                            std::span<const EngineeringRange> ranges);

}  // namespace fmpc

#endif  // FMPC_CORE_TIMESERIES_SCALING_H_
