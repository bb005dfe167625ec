// The raw rule set R1 (Peng & Jang 1994; docs/DESIGN.md §4) and its fuzzy prediction (eq. 8–9).
//
// Rules. For every sample k of an aligned segment with a full window (k ≥ max(n, m) and k + 1
// inside the same segment):
//   antecedent a = [y_k … y_{k−n}, u_k … u_{k−m}]   (ModelSpec::antecedent_dim() elements,
//                                                    order ModelSpec::OutputIndex/InputIndex)
//   consequent c = y_{k+1}                           (ny elements)
// all in scaled units (scaling.h). Multi-input multi-output throughout. Rules never span two
// segments. With RuleOptions::quantization_step q set, every antecedent is snapped to the cell
// centre round(a/q)·q and the rules of one cell merge into one: consequent = mean, count = number
// merged, spread = population standard deviation of the merged consequents (per output).
// Rule order: Build and BuildFromScaled store the rules in the k-d tree's leaf order (for memory
// locality; deterministic for given data and options); FromRules keeps the order given; a decoded
// set keeps the stored order.
//
// Prediction (fuzzy.h, eq. 8–9): the rules inside the query's support box (α_i + β_i per
// element) come from a k-d tree (internal/rule_index.h); ŷ = Σ μ_j c_j / Σ μ_j. Coverage is
// min(1, Σ μ_j). When no rule fires, the answer is the consequent of the nearest rule in the
// scaled max-norm, flagged extrapolated, with coverage 0. RuleSearch::kLinearScan gives the same
// answer (bit for bit: candidates are summed in ascending rule order either way) by scanning
// every rule; it exists as the baseline the benchmark measures against.
//
// Effective fuzzy parameters: α_i = rules.alpha; β_i = rules.beta, else q when quantized, else the
// rules' typical spacing: for at most 4096 evenly spaced rules, the smallest non-zero max-norm
// distance among its 16 L2-nearest rules; β is the median of those (0.01 when no two rules
// differ). They are stored with the set
// (params()) and in its blob, so a decoded set predicts exactly as the built one.
//
// Ownership and thread-safety: RawRuleSet is an immutable value with shared ownership of its
// rules and index: copies are cheap and share them; every const method may be called from many
// threads at once. A default-constructed set is empty (size() == 0) and only good for assignment.
//
// Errors from Build (the message names the field):
//   INVALID_ARGUMENT    spec.Validate() fails; no segment given; a segment's column count is not
//                       ny + nu + nd (Build) or below ny + nu (BuildFromScaled);
//                       a non-finite value (segments[s] row r column c); a scaled value beyond
//                       ±kMaxAbsScaled (a wrong engineering range); q so small that a cell index
//                       overflows
//   FAILED_PRECONDITION no segment is long enough for one window (orders longer than the data)
//   RESOURCE_EXHAUSTED  more than kMaxRules rules
// Errors from DecodeBlob: those of BlobReader (DATA_LOSS, INVALID_ARGUMENT for a wrong magic,
// UNIMPLEMENTED for a newer format) and DATA_LOSS for inconsistent contents.
#ifndef FMPC_CORE_RULES_RAW_RULE_SET_H_
#define FMPC_CORE_RULES_RAW_RULE_SET_H_

#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/autodiff/jet.h"
#include "core/rules/binary_io.h"
#include "core/rules/fuzzy.h"
#include "core/rules/model_spec.h"
#include "core/timeseries/time_grid.h"

namespace fmpc {

namespace internal {
class RuleIndex;
}  // namespace internal

enum class RuleSearch { kIndex, kLinearScan };

// What one fuzzy prediction step found.
struct FuzzyStepInfo {
  double total_membership = 0.0;  // Σ μ_j over the firing rules
  double coverage = 0.0;          // min(1, Σ μ_j); 0 when extrapolated
  int64_t candidates = 0;         // rules inside the support box
  int64_t fired = 0;              // rules with μ_j > 0
  bool extrapolated = false;      // no rule fired: nearest rule used
  int64_t nearest_rule = -1;      // when extrapolated: its index ...
  double nearest_distance = 0.0;  // ... and its scaled max-norm distance to the query
};

struct RawRuleBuildSummary {
  int64_t segments = 0;            // segments given
  int64_t segments_too_short = 0;  // segments without a single full window
  int64_t windows = 0;             // antecedent/consequent pairs seen
  int64_t rules = 0;               // rules kept (windows minus merges)
  double beta = 0.0;               // effective β (element 0; all elements share it today)
};

class RawRuleSet {
 public:
  static constexpr std::string_view kBlobMagic = "FR1\x01";
  static constexpr uint32_t kBlobVersion = 1;
  static constexpr int64_t kMaxRules = 100'000'000;
  static constexpr double kMaxAbsScaled = 1e6;

  RawRuleSet() = default;

  // From aligned segments in engineering units, columns in spec.AllTags() order (disturbance
  // columns are accepted and ignored). `summary` may be null.
  static absl::StatusOr<RawRuleSet> Build(const ModelSpec& spec,
                                          std::span<const AlignedSegment> segments,
                                          RawRuleBuildSummary* summary = nullptr);
  // From segments already scaled, columns = outputs then inputs (ny + nu columns, or more:
  // extra columns are ignored), rows = consecutive samples.
  static absl::StatusOr<RawRuleSet> BuildFromScaled(const ModelSpec& spec,
                                                    std::span<const Eigen::MatrixXd> segments,
                                                    RawRuleBuildSummary* summary = nullptr);
  // From explicit rules (scaled): antecedents [size × dim] and consequents [size × ny], row-major;
  // counts (≥ 1 each) and spreads [size × ny] may be empty (1 and 0). For tests, benchmarks and
  // other rule producers. Same validation as Build (INVALID_ARGUMENT naming the argument).
  static absl::StatusOr<RawRuleSet> FromRules(const ModelSpec& spec,
                                              std::vector<double> antecedents,
                                              std::vector<double> consequents,
                                              std::vector<uint32_t> counts = {},
                                              std::vector<double> spreads = {});

  const ModelSpec& spec() const;
  int64_t size() const;
  int dim() const;  // antecedent elements
  int ny() const;

  // Row-major storage, scaled units. Spans stay valid while any copy of the set lives.
  std::span<const double> antecedents() const;  // size × dim
  std::span<const double> consequents() const;  // size × ny
  std::span<const double> spreads() const;      // size × ny
  std::span<const uint32_t> counts() const;     // size
  std::span<const double> antecedent(int64_t j) const {
    return antecedents().subspan(j * dim(), dim());
  }
  std::span<const double> consequent(int64_t j) const {
    return consequents().subspan(j * ny(), ny());
  }

  // The effective α, β, t-norm (see the file comment).
  const FuzzyParams& params() const;

  // Bytes held in memory: rules, counts, spreads, parameters and the k-d tree.
  size_t MemoryBytes() const;

  // Eq. 8–9 for one query z (dim elements, scaled), writing ŷ (ny elements, scaled). T is double
  // or a Jet; the search runs on the values. The caller guarantees sizes and finite values (see
  // Predict for the checked version).
  template <typename T>
  FuzzyStepInfo PredictStep(const T* z, T* y, RuleSearch search = RuleSearch::kIndex) const;

  // Checked version of PredictStep for doubles: INVALID_ARGUMENT for a wrong size or a
  // non-finite element ("query[3]: must be finite, got nan").
  absl::Status Predict(std::span<const double> query, std::span<double> y, FuzzyStepInfo* info,
                       RuleSearch search = RuleSearch::kIndex) const;

  // Versioned little-endian blob (binary_io.h): the spec, the effective parameters and every
  // rule. Decode(Encode(s)) predicts bit-identically to s.
  std::string EncodeBlob() const;
  static absl::StatusOr<RawRuleSet> DecodeBlob(std::string_view blob);

  // Candidate search on values (the rules inside the support box of z), ascending; and the
  // max-norm nearest rule. Exposed for the templated code above and for tests.
  void Candidates(const double* z, RuleSearch search, std::vector<uint32_t>* out) const;
  int64_t NearestRule(const double* z, RuleSearch search, double* distance) const;

 private:
  struct Data;
  static absl::StatusOr<RawRuleSet> Finish(std::unique_ptr<Data> data, bool reorder);

  std::shared_ptr<const Data> data_;
};

// Encodes / decodes a ModelSpec inside a blob (shared with the fractal rule set's format).
// DecodeModelSpec returns DATA_LOSS for malformed contents and runs ModelSpec::Validate.
void EncodeModelSpec(const ModelSpec& spec, BlobWriter* w);
absl::Status DecodeModelSpec(BlobReader* r, ModelSpec* spec);

// ---------------------------------------------------------------------------------------------
// Implementation of the template.

template <typename T>
FuzzyStepInfo RawRuleSet::PredictStep(const T* z, T* y, RuleSearch search) const {
  const size_t d = static_cast<size_t>(dim());
  std::vector<double> zv(d);
  for (size_t i = 0; i < d; ++i) zv[i] = Value(z[i]);
  std::vector<uint32_t> cand;
  Candidates(zv.data(), search, &cand);
  FuzzyStepInfo info;
  info.candidates = static_cast<int64_t>(cand.size());
  info.total_membership = DefuzzifyCandidates(z, antecedents().data(), consequents().data(), ny(),
                                              cand, params(), y, &info.fired);
  if (info.fired > 0) {
    info.coverage = std::min(1.0, info.total_membership);
    return info;
  }
  info.extrapolated = true;
  info.nearest_rule = NearestRule(zv.data(), search, &info.nearest_distance);
  const std::span<const double> c = consequent(info.nearest_rule);
  for (int r = 0; r < ny(); ++r) y[r] = T(c[static_cast<size_t>(r)]);
  return info;
}

}  // namespace fmpc

#endif  // FMPC_CORE_RULES_RAW_RULE_SET_H_
