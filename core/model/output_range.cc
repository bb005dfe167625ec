#include "core/model/output_range.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_format.h"

namespace fmpc {
namespace {

bool Inside(double v, const EngineeringRange& r) {
  const double pad = kRangeMargin * r.span();
  return std::isfinite(v) && v >= r.lo - pad && v <= r.hi + pad;
}

// How far `v` lies outside the band, in spans (∞ when not finite).
double Outside(double v, const EngineeringRange& r) {
  if (!std::isfinite(v)) return HUGE_VAL;
  const double pad = kRangeMargin * r.span();
  const double below = (r.lo - pad) - v;
  const double above = v - (r.hi + pad);
  return std::max(0.0, std::max(below, above)) / r.span();
}

}  // namespace

std::string RangeViolation::Describe(const ModelSpec& spec) const {
  if (steps == 0) return "";
  const EngineeringRange& r = spec.output_ranges[static_cast<size_t>(output)];
  const double pad = kRangeMargin * r.span();
  return absl::StrFormat("%s = %.6g at step %d, outside [%.6g, %.6g]",
                         spec.output_tags[static_cast<size_t>(output)], value, first_step + 1,
                         r.lo - pad, r.hi + pad);
}

RangeViolation CheckOutputRange(const Eigen::MatrixXd& prediction, const ModelSpec& spec) {
  RangeViolation v;
  if (prediction.rows() != spec.ny()) return v;
  for (Eigen::Index j = 0; j < prediction.cols(); ++j) {
    bool bad = false;
    for (int r = 0; r < spec.ny(); ++r) {
      const EngineeringRange& range = spec.output_ranges[static_cast<size_t>(r)];
      if (Inside(prediction(r, j), range)) continue;
      v.excursion += Outside(prediction(r, j), range);
      if (v.first_step < 0) {
        v.first_step = static_cast<int>(j);
        v.output = r;
        v.value = prediction(r, j);
      }
      bad = true;
    }
    if (bad) ++v.steps;
  }
  return v;
}

}  // namespace fmpc
