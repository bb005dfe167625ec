#include "core/fractal/incremental_rules.h"

#include <algorithm>
#include <string>

#include "absl/strings/str_cat.h"

namespace fmpc {

absl::Status IncrementalLayout::Validate() const {
  if (ny < 1) return absl::InvalidArgumentError(absl::StrCat("ny: must be >= 1, got ", ny));
  if (nu < 1) return absl::InvalidArgumentError(absl::StrCat("nu: must be >= 1, got ", nu));
  if (n < 1) return absl::InvalidArgumentError(absl::StrCat("n: must be >= 1, got ", n));
  if (m < 1) return absl::InvalidArgumentError(absl::StrCat("m: must be >= 1, got ", m));
  return absl::OkStatus();
}

absl::Status IncrementalRules::Append(const IncrementalRules& other) {
  if (!(layout == other.layout)) {
    return absl::InvalidArgumentError("other.layout: must equal this rule set's layout");
  }
  const Eigen::Index n0 = x.cols(), n1 = other.x.cols();
  x.conservativeResize(layout.dim(), n0 + n1);
  x.rightCols(n1) = other.x;
  u_level.conservativeResize(layout.nu, n0 + n1);
  u_level.rightCols(n1) = other.u_level;
  y_level.conservativeResize(layout.ny, n0 + n1);
  y_level.rightCols(n1) = other.y_level;
  return absl::OkStatus();
}

long long IncrementalRules::bytes() const {
  return static_cast<long long>(sizeof(*this)) +
         static_cast<long long>(sizeof(double)) * (x.size() + u_level.size() + y_level.size());
}

absl::StatusOr<IncrementalRules> ExtractIncrementalRules(const std::vector<ScaledSegment>& segments,
                                                         const IncrementalLayout& layout) {
  if (absl::Status s = layout.Validate(); !s.ok()) return s;
  const int lag = layout.lag();
  long long total = 0;
  for (size_t i = 0; i < segments.size(); ++i) {
    const ScaledSegment& seg = segments[i];
    const std::string name = absl::StrCat("segments[", i, "]");
    if (seg.y.cols() != layout.ny) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, ".y: expected ", layout.ny, " columns (ny), got ", seg.y.cols()));
    }
    if (seg.u.cols() != layout.nu) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, ".u: expected ", layout.nu, " columns (nu), got ", seg.u.cols()));
    }
    if (seg.y.rows() != seg.u.rows()) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, ": y has ", seg.y.rows(), " rows but u has ", seg.u.rows()));
    }
    if (!seg.y.allFinite() || !seg.u.allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat(name, ": contains NaN or Inf"));
    }
    total += std::max<long long>(0, seg.y.rows() - 1 - lag);
  }
  if (total == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("segments: need at least one segment of lag + 2 = ", lag + 2,
                     " samples (n = ", layout.n, ", m = ", layout.m, "), got none"));
  }
  IncrementalRules rules;
  rules.layout = layout;
  rules.x.resize(layout.dim(), total);
  rules.u_level.resize(layout.nu, total);
  rules.y_level.resize(layout.ny, total);
  Eigen::Index col = 0;
  for (const ScaledSegment& seg : segments) {
    const Eigen::Index t_count = seg.y.rows();
    for (Eigen::Index k = lag; k + 1 < t_count; ++k, ++col) {
      auto x = rules.x.col(col);
      x.segment(layout.o_offset(), layout.ny) = (seg.y.row(k + 1) - seg.y.row(k)).transpose();
      for (int i = 0; i < layout.n; ++i) {
        x.segment(layout.h_offset() + i * layout.ny, layout.ny) =
            (seg.y.row(k - i) - seg.y.row(k - i - 1)).transpose();
      }
      for (int j = 0; j < layout.m; ++j) {
        x.segment(layout.c_offset() + j * layout.nu, layout.nu) =
            (seg.u.row(k - j) - seg.u.row(k - j - 1)).transpose();
      }
      rules.u_level.col(col) = seg.u.row(k).transpose();
      rules.y_level.col(col) = seg.y.row(k).transpose();
    }
  }
  return rules;
}

}  // namespace fmpc
