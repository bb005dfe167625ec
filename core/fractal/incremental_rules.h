// Incremental rules R2 (the paper's §2.3, Definition 1; docs/DESIGN.md §4 "R2").
//
// From scaled, sample-aligned segments of plant data, every time k with a full window gives one
// rule X = [o | h | c]:
//   o = Δy_{k+1}                              (ny values)
//   h = [Δy_k, Δy_{k−1}, …, Δy_{k−n+1}]       (n blocks of ny values, newest first)
//   c = [Δu_k, Δu_{k−1}, …, Δu_{k−m+1}]       (m blocks of nu values, newest first)
// with Δv_k = v_k − v_{k−1}. A rule at k needs y_{k−n} … y_{k+1} and u_{k−m} … u_k, so a
// segment of T samples gives T − 1 − max(n, m) rules (none if shorter); rules never span
// segments. Beside X every rule keeps its absolute levels u_k and y_k (optional context:
// disturbances move y_k but not the input level u_k).
//
// Units: everything is scaled, (v − lo)/(hi − lo) with the model's engineering ranges, so that
// tolerances are dimensionless. Time runs down the rows of a segment: y is T × ny, u is T × nu,
// and u_k is the input applied from sample k to k+1 (y_{k+1} responds to u_k).
//
// Thread-safety: value types; const methods may be called concurrently.
#ifndef FMPC_CORE_FRACTAL_INCREMENTAL_RULES_H_
#define FMPC_CORE_FRACTAL_INCREMENTAL_RULES_H_

#include <Eigen/Core>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace fmpc {

// Dimensions of an R2 rule. Offsets index into X = [o | h | c].
struct IncrementalLayout {
  int ny = 1;  // outputs
  int nu = 1;  // inputs
  int n = 3;   // output order: h holds n increments of y
  int m = 3;   // input order: c holds m increments of u

  int o_size() const { return ny; }
  int h_size() const { return ny * n; }
  int c_size() const { return nu * m; }
  int o_offset() const { return 0; }
  int h_offset() const { return ny; }
  int c_offset() const { return ny + ny * n; }
  int dim() const { return ny + ny * n + nu * m; }
  // Samples of history a rule needs before its k: max(n, m).
  int lag() const { return n > m ? n : m; }

  // INVALID_ARGUMENT unless ny, nu >= 1, n >= 1, m >= 1 (each field named).
  absl::Status Validate() const;
  bool operator==(const IncrementalLayout& o) const {
    return ny == o.ny && nu == o.nu && n == o.n && m == o.m;
  }
};

// One gap-free stretch of scaled, aligned data (time down the rows).
struct ScaledSegment {
  Eigen::MatrixXd y;  // T × ny, scaled outputs
  Eigen::MatrixXd u;  // T × nu, scaled inputs
};

// The R2 rule set: one column per rule.
struct IncrementalRules {
  IncrementalLayout layout;
  Eigen::MatrixXd x;        // dim × N, rule X = [o | h | c] per column
  Eigen::MatrixXd u_level;  // nu × N, u_k of each rule (scaled)
  Eigen::MatrixXd y_level;  // ny × N, y_k of each rule (scaled)

  int size() const { return static_cast<int>(x.cols()); }
  // Appends another rule set of the same layout (no merging: R ∪ R' as a multiset).
  // INVALID_ARGUMENT if the layouts differ.
  absl::Status Append(const IncrementalRules& other);
  // Bytes held in memory (Table 3 column "set R").
  long long bytes() const;
};

// Extracts R2 from segments. Segments shorter than lag() + 2 samples contribute no rule.
// Errors (INVALID_ARGUMENT, message names the field): invalid layout; a segment whose y/u column
// counts differ from ny/nu or whose y and u row counts differ; NaN/Inf in any value; no segment
// long enough to give a single rule ("segments: need at least lag + 2 = … samples").
absl::StatusOr<IncrementalRules> ExtractIncrementalRules(const std::vector<ScaledSegment>& segments,
                                                         const IncrementalLayout& layout);

}  // namespace fmpc

#endif  // FMPC_CORE_FRACTAL_INCREMENTAL_RULES_H_
