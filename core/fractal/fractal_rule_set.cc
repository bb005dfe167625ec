#include "core/fractal/fractal_rule_set.h"

#include <limits>
#include <numeric>
#include <span>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/rules/binary_io.h"

namespace fmpc {
namespace {

constexpr std::string_view kMagic("FRS\0", 4);
constexpr uint32_t kVersion = 1;
// Upper bound on any array in a blob: keeps a corrupted count from allocating (2^31 entries).
constexpr size_t kMaxCount = size_t{1} << 31;

void PutMatrix(BlobWriter& w, const Eigen::MatrixXd& m) {
  w.PutI64(m.rows());
  w.PutI64(m.cols());
  w.PutDoubles(std::span<const double>(m.data(), static_cast<size_t>(m.size())));
}

absl::Status GetMatrix(BlobReader& r, std::string_view field, Eigen::Index rows,
                       Eigen::MatrixXd* m) {
  int64_t got_rows = 0, cols = 0;
  FMPC_RETURN_IF_ERROR(r.GetI64(field, &got_rows));
  FMPC_RETURN_IF_ERROR(r.GetI64(field, &cols));
  if (got_rows != rows || cols < 0) {
    return absl::InvalidArgumentError(absl::StrCat(std::string(field), ": expected ", rows,
                                                   " rows, got ", got_rows, " × ", cols));
  }
  std::vector<double> v;
  FMPC_RETURN_IF_ERROR(r.GetDoubles(field, kMaxCount, &v));
  // cols comes from the blob: compare by division so that rows × cols cannot overflow.
  if (cols > static_cast<int64_t>(v.size()) / rows ||
      v.size() != static_cast<size_t>(rows * cols)) {
    return absl::InvalidArgumentError(
        absl::StrCat(std::string(field), ": element count does not match shape"));
  }
  *m = Eigen::Map<const Eigen::MatrixXd>(v.data(), rows, cols);
  return absl::OkStatus();
}

template <typename I>
void PutInts(BlobWriter& w, const std::vector<I>& v) {
  std::vector<uint64_t> u(v.size());
  for (size_t i = 0; i < v.size(); ++i) u[i] = static_cast<uint64_t>(static_cast<int64_t>(v[i]));
  w.PutU64s(u);
}

template <typename I>
absl::Status GetInts(BlobReader& r, std::string_view field, std::vector<I>* v) {
  std::vector<uint64_t> u;
  FMPC_RETURN_IF_ERROR(r.GetU64s(field, kMaxCount, &u));
  v->resize(u.size());
  for (size_t i = 0; i < u.size(); ++i) (*v)[i] = static_cast<I>(static_cast<int64_t>(u[i]));
  return absl::OkStatus();
}

}  // namespace

int64_t FractalRuleSet::rules_represented() const {
  return std::accumulate(count.begin(), count.end(), int64_t{0});
}

long long FractalRuleSet::bytes() const {
  return static_cast<long long>(sizeof(*this)) +
         static_cast<long long>(sizeof(double)) *
             (x.size() + u_level.size() + y_level.size() + static_cast<long long>(scales.size())) +
         static_cast<long long>(sizeof(int64_t)) *
             static_cast<long long>(count.size() + group_keys.size() + scale_offsets.size()) +
         static_cast<long long>(sizeof(int32_t) * group.size() + quiescent.size());
}

IncrementalRules FractalRuleSet::AsRules() const {
  IncrementalRules r;
  r.layout = layout;
  r.x = x;
  r.u_level = u_level;
  r.y_level = y_level;
  return r;
}

absl::Status FractalRuleSet::CheckConsistent() const {
  if (absl::Status s = layout.Validate(); !s.ok()) return s;
  if (absl::Status s = options.Validate(); !s.ok()) return s;
  const Eigen::Index s_count = x.cols();
  const size_t us = static_cast<size_t>(s_count);
  if (x.rows() != layout.dim())
    return absl::InvalidArgumentError("x: rows differ from layout.dim()");
  if (u_level.rows() != layout.nu || u_level.cols() != s_count) {
    return absl::InvalidArgumentError("u_level: must be nu × size()");
  }
  if (y_level.rows() != layout.ny || y_level.cols() != s_count) {
    return absl::InvalidArgumentError("y_level: must be ny × size()");
  }
  if (count.size() != us || quiescent.size() != us || group.size() != us) {
    return absl::InvalidArgumentError("count/quiescent/group: must have size() entries");
  }
  if (scale_offsets.size() != us + 1 || scale_offsets.front() != 0 ||
      scale_offsets.back() != static_cast<int64_t>(scales.size())) {
    return absl::InvalidArgumentError(
        "scale_offsets: must have size() + 1 entries from 0 to |scales|");
  }
  for (size_t s = 0; s < us; ++s) {
    if (scale_offsets[s + 1] < scale_offsets[s]) {
      return absl::InvalidArgumentError("scale_offsets: must be non-decreasing");
    }
    // Bounded so that rules_represented() cannot overflow (at most 2^31 entries of 2^31 each).
    if (count[s] < 1 || count[s] > static_cast<int64_t>(kMaxCount)) {
      return absl::InvalidArgumentError("count: entries must be in [1, 2^31]");
    }
  }
  if (group_key_size < 0 ||
      (group_key_size > 0 && group_keys.size() % static_cast<size_t>(group_key_size) != 0)) {
    return absl::InvalidArgumentError("group_keys: size must be a multiple of group_key_size");
  }
  const int groups = group_count();
  for (int32_t g : group) {
    if (g < 0 || g >= groups) return absl::InvalidArgumentError("group: index out of range");
  }
  if (!x.allFinite() || !u_level.allFinite() || !y_level.allFinite()) {
    return absl::InvalidArgumentError("x/u_level/y_level: contain NaN or Inf");
  }
  return absl::OkStatus();
}

std::string EncodeFractalRuleSet(const FractalRuleSet& set) {
  BlobWriter w(kMagic, kVersion);
  w.PutI32(set.layout.ny);
  w.PutI32(set.layout.nu);
  w.PutI32(set.layout.n);
  w.PutI32(set.layout.m);
  w.PutI32(static_cast<int32_t>(set.options.mode));
  w.PutF64(set.options.epsilon);
  w.PutF64(set.options.eta);
  w.PutBool(set.options.positive_scale_only);
  w.PutF64(set.options.control_quantum);
  w.PutF64(set.options.context_band);
  PutMatrix(w, set.x);
  PutMatrix(w, set.u_level);
  PutMatrix(w, set.y_level);
  PutInts(w, set.count);
  PutInts(w, set.quiescent);
  PutInts(w, set.group);
  w.PutI32(set.group_key_size);
  PutInts(w, set.group_keys);
  w.PutDoubles(set.scales);
  PutInts(w, set.scale_offsets);
  return w.Finish();
}

absl::StatusOr<FractalRuleSet> DecodeFractalRuleSet(std::string_view blob) {
  FMPC_ASSIGN_OR_RETURN(BlobReader r, BlobReader::Open(blob, kMagic, 1, kVersion));
  FractalRuleSet set;
  int32_t mode = 0;
  FMPC_RETURN_IF_ERROR(r.GetI32("layout.ny", &set.layout.ny));
  FMPC_RETURN_IF_ERROR(r.GetI32("layout.nu", &set.layout.nu));
  FMPC_RETURN_IF_ERROR(r.GetI32("layout.n", &set.layout.n));
  FMPC_RETURN_IF_ERROR(r.GetI32("layout.m", &set.layout.m));
  FMPC_RETURN_IF_ERROR(set.layout.Validate());
  // The sizes come from the blob: layout.dim() must not overflow int (fuzz_fractal_rule_set_blob).
  const int64_t dim = int64_t{set.layout.ny} * (int64_t{set.layout.n} + 1) +
                      int64_t{set.layout.nu} * int64_t{set.layout.m};
  if (dim > std::numeric_limits<int32_t>::max()) {
    return absl::InvalidArgumentError(absl::StrCat("layout: dimension ", dim, " too large"));
  }
  FMPC_RETURN_IF_ERROR(r.GetI32("options.mode", &mode));
  if (mode != 0 && mode != 1) {
    return absl::InvalidArgumentError(absl::StrCat("options.mode: unknown value ", mode));
  }
  set.options.mode = static_cast<SimilarityMode>(mode);
  FMPC_RETURN_IF_ERROR(r.GetF64("options.epsilon", &set.options.epsilon));
  FMPC_RETURN_IF_ERROR(r.GetF64("options.eta", &set.options.eta));
  FMPC_RETURN_IF_ERROR(r.GetBool("options.positive_scale_only", &set.options.positive_scale_only));
  FMPC_RETURN_IF_ERROR(r.GetF64("options.control_quantum", &set.options.control_quantum));
  FMPC_RETURN_IF_ERROR(r.GetF64("options.context_band", &set.options.context_band));
  FMPC_RETURN_IF_ERROR(GetMatrix(r, "x", set.layout.dim(), &set.x));
  FMPC_RETURN_IF_ERROR(GetMatrix(r, "u_level", set.layout.nu, &set.u_level));
  FMPC_RETURN_IF_ERROR(GetMatrix(r, "y_level", set.layout.ny, &set.y_level));
  FMPC_RETURN_IF_ERROR(GetInts(r, "count", &set.count));
  FMPC_RETURN_IF_ERROR(GetInts(r, "quiescent", &set.quiescent));
  FMPC_RETURN_IF_ERROR(GetInts(r, "group", &set.group));
  FMPC_RETURN_IF_ERROR(r.GetI32("group_key_size", &set.group_key_size));
  FMPC_RETURN_IF_ERROR(GetInts(r, "group_keys", &set.group_keys));
  FMPC_RETURN_IF_ERROR(r.GetDoubles("scales", kMaxCount, &set.scales));
  FMPC_RETURN_IF_ERROR(GetInts(r, "scale_offsets", &set.scale_offsets));
  FMPC_RETURN_IF_ERROR(r.ExpectEnd());
  if (absl::Status s = set.CheckConsistent(); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("blob: inconsistent: ", s.message()));
  }
  return set;
}

}  // namespace fmpc
