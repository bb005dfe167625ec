#include "core/timeseries/scaling.h"

#include <cassert>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace fmpc {

absl::Status ValidateRange(std::string_view tag, const EngineeringRange& range) {
  const absl::string_view name(tag.data(), tag.size());
  if (!std::isfinite(range.lo) || !std::isfinite(range.hi)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "range[", name, "]: lo and hi must be finite, got lo=", range.lo, " hi=", range.hi));
  }
  if (!(range.hi > range.lo)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "range[", name, "]: hi must be greater than lo, got lo=", range.lo, " hi=", range.hi));
  }
  // A span that overflows to infinity would turn every scaled value into 0.
  if (!std::isfinite(range.hi - range.lo)) {
    return absl::InvalidArgumentError(
        absl::StrCat("range[", name, "]: hi - lo overflows, got lo=", range.lo, " hi=", range.hi));
  }
  return absl::OkStatus();
}

namespace {

template <bool kScale, bool kColumns>
Eigen::MatrixXd Apply(const Eigen::MatrixXd& values, std::span<const EngineeringRange> ranges) {
  assert(static_cast<size_t>(kColumns ? values.cols() : values.rows()) == ranges.size());
  Eigen::MatrixXd out(values.rows(), values.cols());
  for (Eigen::Index r = 0; r < values.rows(); ++r) {
    for (Eigen::Index c = 0; c < values.cols(); ++c) {
      const EngineeringRange& range = ranges[static_cast<size_t>(kColumns ? c : r)];
      out(r, c) = kScale ? Scale(values(r, c), range) : Unscale(values(r, c), range);
    }
  }
  return out;
}

}  // namespace

Eigen::MatrixXd ScaleColumns(const Eigen::MatrixXd& values,
                             std::span<const EngineeringRange> ranges) {
  return Apply<true, true>(values, ranges);
}
Eigen::MatrixXd UnscaleColumns(const Eigen::MatrixXd& values,
                               std::span<const EngineeringRange> ranges) {
  return Apply<false, true>(values, ranges);
}
Eigen::MatrixXd ScaleRows(const Eigen::MatrixXd& values, std::span<const EngineeringRange> ranges) {
  return Apply<true, false>(values, ranges);
}
Eigen::MatrixXd UnscaleRows(const Eigen::MatrixXd& values,
                            std::span<const EngineeringRange> ranges) {
  return Apply<false, false>(values, ranges);
}

}  // namespace fmpc
