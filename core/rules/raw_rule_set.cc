#include "core/rules/raw_rule_set.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/rules/internal/rule_index.h"
#include "core/timeseries/scaling.h"

namespace fmpc {

struct RawRuleSet::Data {
  ModelSpec spec;
  int dim = 0;
  int ny = 0;
  std::vector<double> antecedents;
  std::vector<double> consequents;
  std::vector<double> spreads;
  std::vector<uint32_t> counts;
  FuzzyParams params;
  std::vector<double> support;  // α_i + β_i, the half-widths of the candidate box
  std::unique_ptr<internal::RuleIndex> index;

  int64_t size() const { return static_cast<int64_t>(counts.size()); }
};

namespace {

constexpr double kDefaultBeta = 0.01;
constexpr size_t kBetaSampleRules = 4096;
constexpr size_t kBetaNeighbours = 16;
// Cell indices must stay exactly representable: |a/q| below 2^52.
constexpr double kMaxCellIndex = 4503599627370496.0;

// Accumulates one cell's consequents (Welford, per output) and keeps the first appearance order.
struct CellAccumulator {
  std::vector<double> antecedents;  // cell centres, row-major
  std::vector<double> mean;         // row-major size × ny
  std::vector<double> m2;
  std::vector<uint32_t> counts;
  absl::flat_hash_map<std::string, uint32_t> cell_of_key;
};

absl::Status AddWindow(const ModelSpec& spec, const double* a, const double* c,
                       std::vector<double>* scratch_cell, CellAccumulator* acc) {
  const size_t dim = static_cast<size_t>(spec.antecedent_dim());
  const size_t ny = static_cast<size_t>(spec.ny());
  const bool quantize = spec.rules.quantization_step.has_value();
  uint32_t j = static_cast<uint32_t>(acc->counts.size());
  bool fresh = true;
  if (quantize) {
    const double q = *spec.rules.quantization_step;
    std::string key(dim * sizeof(int64_t), '\0');
    scratch_cell->resize(dim);
    for (size_t i = 0; i < dim; ++i) {
      const double cell = std::round(a[i] / q);
      if (!(std::abs(cell) < kMaxCellIndex)) {
        return absl::InvalidArgumentError(
            absl::StrCat("rules.quantization_step: ", q, " is too small for scaled value ", a[i]));
      }
      const int64_t ci = static_cast<int64_t>(cell);
      std::memcpy(key.data() + i * sizeof(int64_t), &ci, sizeof(int64_t));
      (*scratch_cell)[i] = cell * q;
    }
    auto [it, inserted] = acc->cell_of_key.try_emplace(std::move(key), j);
    fresh = inserted;
    j = it->second;
    a = scratch_cell->data();
  }
  if (fresh) {
    if (static_cast<int64_t>(acc->counts.size()) >= RawRuleSet::kMaxRules) {
      return absl::ResourceExhaustedError(
          absl::StrCat("rules: more than ", RawRuleSet::kMaxRules, " rules"));
    }
    acc->antecedents.insert(acc->antecedents.end(), a, a + dim);
    acc->mean.insert(acc->mean.end(), c, c + ny);
    acc->m2.insert(acc->m2.end(), ny, 0.0);
    acc->counts.push_back(1);
    return absl::OkStatus();
  }
  const uint32_t n = ++acc->counts[j];
  for (size_t r = 0; r < ny; ++r) {
    double& mean = acc->mean[ny * j + r];
    const double delta = c[r] - mean;
    mean += delta / n;
    acc->m2[ny * j + r] += delta * (c[r] - mean);
  }
  return absl::OkStatus();
}

absl::Status CheckScaledSegment(const ModelSpec& spec, const Eigen::MatrixXd& seg, size_t s) {
  const int cols = spec.ny() + spec.nu();
  if (seg.cols() < cols) {
    return absl::InvalidArgumentError(
        absl::StrCat("segments[", s, "]: needs ny + nu = ", cols, " columns, got ", seg.cols()));
  }
  for (Eigen::Index c = 0; c < cols; ++c) {
    for (Eigen::Index r = 0; r < seg.rows(); ++r) {
      const double v = seg(r, c);
      if (!std::isfinite(v)) {
        return absl::InvalidArgumentError(
            absl::StrCat("segments[", s, "] row ", r, " column ", c, ": must be finite, got ", v));
      }
      if (std::abs(v) > RawRuleSet::kMaxAbsScaled) {
        return absl::InvalidArgumentError(absl::StrCat(
            "segments[", s, "] row ", r, " column ", c, ": scaled value ", v, " is beyond ±",
            RawRuleSet::kMaxAbsScaled, "; check the engineering range"));
      }
    }
  }
  return absl::OkStatus();
}

// Median over sampled rules of the max-norm distance to the nearest distinct rule.
double TypicalSpacing(const internal::RuleIndex& index, const std::vector<double>& ante, size_t n,
                      size_t dim) {
  const size_t stride = std::max<size_t>(1, n / kBetaSampleRules);
  std::vector<double> spacing;
  std::vector<uint32_t> nb;
  for (size_t j = 0; j < n; j += stride) {
    const double* p = ante.data() + dim * j;
    index.NearestInMetric(p, kBetaNeighbours, &nb);
    double best = std::numeric_limits<double>::infinity();
    for (uint32_t k : nb) {
      double d = 0.0;
      for (size_t i = 0; i < dim; ++i) d = std::max(d, std::abs(p[i] - ante[dim * k + i]));
      if (d > 0.0) best = std::min(best, d);
    }
    if (std::isfinite(best)) spacing.push_back(best);
  }
  if (spacing.empty()) return kDefaultBeta;
  std::nth_element(spacing.begin(), spacing.begin() + static_cast<ptrdiff_t>(spacing.size() / 2),
                   spacing.end());
  return spacing[spacing.size() / 2];
}

absl::Status CheckFiniteVector(const std::vector<double>& v, std::string_view field,
                               bool non_negative) {
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i]) || (non_negative && v[i] < 0.0)) {
      return absl::InvalidArgumentError(
          absl::StrCat(absl::string_view(field.data(), field.size()), "[", i, "]: must be finite",
                       non_negative ? " and ≥ 0" : "", ", got ", v[i]));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<RawRuleSet> RawRuleSet::Finish(std::unique_ptr<Data> d, bool reorder) {
  const size_t n = d->counts.size();
  const size_t dim = static_cast<size_t>(d->dim);
  if (d->params.alpha.empty()) {  // fresh build: derive the effective parameters
    const RuleOptions& ro = d->spec.rules;
    double beta = kDefaultBeta;
    if (ro.beta.has_value()) {
      beta = *ro.beta;
    } else if (ro.quantization_step.has_value()) {
      beta = *ro.quantization_step;
    } else {
      // A zero-support index is a plain L2 tree: enough to find each rule's neighbours.
      const internal::RuleIndex l2(d->antecedents.data(), n, d->dim, std::vector<double>(dim));
      beta = TypicalSpacing(l2, d->antecedents, n, dim);
    }
    d->params.alpha.assign(dim, ro.alpha);
    d->params.beta.assign(dim, beta);
    d->params.t_norm = ro.t_norm;
    d->params.softmin_sharpness = ro.softmin_sharpness;
  }
  d->support.resize(dim);
  for (size_t i = 0; i < dim; ++i) d->support[i] = d->params.support(static_cast<int>(i));
  if (!reorder) {
    d->index = std::make_unique<internal::RuleIndex>(d->antecedents.data(), n, d->dim, d->support);
  } else {
    std::vector<uint32_t> perm;
    d->index =
        internal::RuleIndex::BuildReordered(d->antecedents.data(), n, d->dim, d->support, &perm);
    const size_t ny = static_cast<size_t>(d->ny);
    std::vector<double> cons(d->consequents.size()), spreads(d->spreads.size());
    std::vector<uint32_t> counts(n);
    for (size_t k = 0; k < n; ++k) {
      std::copy_n(d->consequents.data() + ny * perm[k], ny, cons.data() + ny * k);
      std::copy_n(d->spreads.data() + ny * perm[k], ny, spreads.data() + ny * k);
      counts[k] = d->counts[perm[k]];
    }
    d->consequents = std::move(cons);
    d->spreads = std::move(spreads);
    d->counts = std::move(counts);
  }
  RawRuleSet set;
  set.data_ = std::move(d);
  return set;
}

absl::StatusOr<RawRuleSet> RawRuleSet::BuildFromScaled(const ModelSpec& spec,
                                                       std::span<const Eigen::MatrixXd> segments,
                                                       RawRuleBuildSummary* summary) {
  FMPC_RETURN_IF_ERROR(spec.Validate());
  if (segments.empty()) return absl::InvalidArgumentError("segments: must not be empty");
  const int n = spec.output_order;
  const int m = spec.input_order;
  const int ny = spec.ny();
  const int nu = spec.nu();
  const int lag = std::max(n, m);
  const size_t dim = static_cast<size_t>(spec.antecedent_dim());
  RawRuleBuildSummary local;
  RawRuleBuildSummary& sum = summary != nullptr ? *summary : local;
  sum = RawRuleBuildSummary{};
  sum.segments = static_cast<int64_t>(segments.size());

  CellAccumulator acc;
  std::vector<double> a(dim), c(static_cast<size_t>(ny)), scratch;
  Eigen::Index longest = 0;
  for (size_t s = 0; s < segments.size(); ++s) {
    const Eigen::MatrixXd& seg = segments[s];
    FMPC_RETURN_IF_ERROR(CheckScaledSegment(spec, seg, s));
    longest = std::max(longest, seg.rows());
    if (seg.rows() < lag + 2) {
      ++sum.segments_too_short;
      continue;
    }
    for (Eigen::Index k = lag; k + 1 < seg.rows(); ++k) {
      for (int l = 0; l <= n; ++l) {
        for (int ch = 0; ch < ny; ++ch)
          a[static_cast<size_t>(spec.OutputIndex(l, ch))] = seg(k - l, ch);
      }
      for (int l = 0; l <= m; ++l) {
        for (int ch = 0; ch < nu; ++ch) {
          a[static_cast<size_t>(spec.InputIndex(l, ch))] = seg(k - l, ny + ch);
        }
      }
      for (int ch = 0; ch < ny; ++ch) c[static_cast<size_t>(ch)] = seg(k + 1, ch);
      FMPC_RETURN_IF_ERROR(AddWindow(spec, a.data(), c.data(), &scratch, &acc));
      ++sum.windows;
    }
  }
  if (acc.counts.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat("segments: a rule needs max(output_order, input_order) + 2 = ", lag + 2,
                     " consecutive samples; the longest segment has ", longest));
  }
  auto d = std::make_unique<Data>();
  d->spec = spec;
  d->dim = static_cast<int>(dim);
  d->ny = ny;
  d->antecedents = std::move(acc.antecedents);
  d->consequents = std::move(acc.mean);
  d->spreads = std::move(acc.m2);
  for (size_t j = 0; j < acc.counts.size(); ++j) {
    for (size_t r = 0; r < static_cast<size_t>(ny); ++r) {
      double& v = d->spreads[static_cast<size_t>(ny) * j + r];
      v = std::sqrt(std::max(0.0, v / acc.counts[j]));
    }
  }
  d->counts = std::move(acc.counts);
  sum.rules = d->size();
  FMPC_ASSIGN_OR_RETURN(RawRuleSet set, Finish(std::move(d), /*reorder=*/true));
  sum.beta = set.params().beta[0];
  return set;
}

absl::StatusOr<RawRuleSet> RawRuleSet::Build(const ModelSpec& spec,
                                             std::span<const AlignedSegment> segments,
                                             RawRuleBuildSummary* summary) {
  FMPC_RETURN_IF_ERROR(spec.Validate());
  if (segments.empty()) return absl::InvalidArgumentError("segments: must not be empty");
  const std::vector<EngineeringRange> ranges = spec.AllRanges();
  const std::vector<std::string> tags = spec.AllTags();
  const int used = spec.ny() + spec.nu();
  std::vector<Eigen::MatrixXd> scaled;
  scaled.reserve(segments.size());
  for (size_t s = 0; s < segments.size(); ++s) {
    const Eigen::MatrixXd& v = segments[s].values;
    if (v.cols() != static_cast<Eigen::Index>(tags.size())) {
      return absl::InvalidArgumentError(
          absl::StrCat("segments[", s, "]: needs ", tags.size(),
                       " columns (outputs, inputs, disturbances), got ", v.cols()));
    }
    for (Eigen::Index c = 0; c < used; ++c) {
      for (Eigen::Index r = 0; r < v.rows(); ++r) {
        if (!std::isfinite(v(r, c))) {
          return absl::InvalidArgumentError(absl::StrCat("segments[", s, "] row ", r, " column ", c,
                                                         " (", tags[static_cast<size_t>(c)],
                                                         "): must be finite, got ", v(r, c)));
        }
      }
    }
    scaled.push_back(
        ScaleColumns(v.leftCols(used), std::span<const EngineeringRange>(ranges.data(), used)));
  }
  return BuildFromScaled(spec, scaled, summary);
}

absl::StatusOr<RawRuleSet> RawRuleSet::FromRules(const ModelSpec& spec,
                                                 std::vector<double> antecedents,
                                                 std::vector<double> consequents,
                                                 std::vector<uint32_t> counts,
                                                 std::vector<double> spreads) {
  FMPC_RETURN_IF_ERROR(spec.Validate());
  const size_t dim = static_cast<size_t>(spec.antecedent_dim());
  const size_t ny = static_cast<size_t>(spec.ny());
  if (antecedents.empty() || antecedents.size() % dim != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("antecedents: must hold a positive multiple of antecedent_dim = ", dim,
                     " values, got ", antecedents.size()));
  }
  const size_t n = antecedents.size() / dim;
  if (static_cast<int64_t>(n) > kMaxRules) {
    return absl::ResourceExhaustedError(
        absl::StrCat("antecedents: more than ", kMaxRules, " rules"));
  }
  if (consequents.size() != n * ny) {
    return absl::InvalidArgumentError(absl::StrCat("consequents: must hold size × ny = ", n * ny,
                                                   " values, got ", consequents.size()));
  }
  if (counts.empty()) counts.assign(n, 1);
  if (spreads.empty()) spreads.assign(n * ny, 0.0);
  if (counts.size() != n) {
    return absl::InvalidArgumentError(
        absl::StrCat("counts: must hold ", n, " values, got ", counts.size()));
  }
  if (spreads.size() != n * ny) {
    return absl::InvalidArgumentError(
        absl::StrCat("spreads: must hold ", n * ny, " values, got ", spreads.size()));
  }
  FMPC_RETURN_IF_ERROR(CheckFiniteVector(antecedents, "antecedents", false));
  FMPC_RETURN_IF_ERROR(CheckFiniteVector(consequents, "consequents", false));
  FMPC_RETURN_IF_ERROR(CheckFiniteVector(spreads, "spreads", true));
  for (size_t j = 0; j < n; ++j) {
    if (counts[j] == 0) {
      return absl::InvalidArgumentError(absl::StrCat("counts[", j, "]: must be ≥ 1, got 0"));
    }
  }
  auto d = std::make_unique<Data>();
  d->spec = spec;
  d->dim = static_cast<int>(dim);
  d->ny = static_cast<int>(ny);
  d->antecedents = std::move(antecedents);
  d->consequents = std::move(consequents);
  d->spreads = std::move(spreads);
  d->counts = std::move(counts);
  return Finish(std::move(d), /*reorder=*/false);
}

// Accessors. A default-constructed set has no data: the accessors then describe an empty set.
const ModelSpec& RawRuleSet::spec() const {
  static const ModelSpec kEmpty;
  return data_ ? data_->spec : kEmpty;
}
int64_t RawRuleSet::size() const { return data_ ? data_->size() : 0; }
int RawRuleSet::dim() const { return data_ ? data_->dim : 0; }
int RawRuleSet::ny() const { return data_ ? data_->ny : 0; }
std::span<const double> RawRuleSet::antecedents() const {
  return data_ ? std::span<const double>(data_->antecedents) : std::span<const double>();
}
std::span<const double> RawRuleSet::consequents() const {
  return data_ ? std::span<const double>(data_->consequents) : std::span<const double>();
}
std::span<const double> RawRuleSet::spreads() const {
  return data_ ? std::span<const double>(data_->spreads) : std::span<const double>();
}
std::span<const uint32_t> RawRuleSet::counts() const {
  return data_ ? std::span<const uint32_t>(data_->counts) : std::span<const uint32_t>();
}
const FuzzyParams& RawRuleSet::params() const {
  static const FuzzyParams kEmpty;
  return data_ ? data_->params : kEmpty;
}

size_t RawRuleSet::MemoryBytes() const {
  size_t bytes = sizeof(RawRuleSet);
  if (!data_) return bytes;
  const Data& d = *data_;
  bytes += sizeof(Data) + sizeof(internal::RuleIndex);
  bytes += d.antecedents.capacity() * sizeof(double) + d.consequents.capacity() * sizeof(double) +
           d.spreads.capacity() * sizeof(double) + d.counts.capacity() * sizeof(uint32_t) +
           (d.params.alpha.capacity() + d.params.beta.capacity() + d.support.capacity()) *
               sizeof(double);
  for (const std::string& t : d.spec.AllTags()) bytes += t.capacity();
  bytes += d.index->MemoryBytes();
  return bytes;
}

void RawRuleSet::Candidates(const double* z, RuleSearch search, std::vector<uint32_t>* out) const {
  if (search == RuleSearch::kIndex) {
    data_->index->InBox(z, out);
  } else {
    data_->index->InBoxLinear(z, out);
  }
}

int64_t RawRuleSet::NearestRule(const double* z, RuleSearch search, double* distance) const {
  return search == RuleSearch::kIndex ? data_->index->NearestMaxNorm(z, distance)
                                      : data_->index->NearestMaxNormLinear(z, distance);
}

absl::Status RawRuleSet::Predict(std::span<const double> query, std::span<double> y,
                                 FuzzyStepInfo* info, RuleSearch search) const {
  if (!data_) return absl::FailedPreconditionError("rule set: empty");
  if (query.size() != static_cast<size_t>(dim())) {
    return absl::InvalidArgumentError(
        absl::StrCat("query: must have antecedent_dim = ", dim(), " elements, got ", query.size()));
  }
  if (y.size() != static_cast<size_t>(ny())) {
    return absl::InvalidArgumentError(
        absl::StrCat("y: must have ny = ", ny(), " elements, got ", y.size()));
  }
  for (size_t i = 0; i < query.size(); ++i) {
    if (!std::isfinite(query[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat("query[", i, "]: must be finite, got ", query[i]));
    }
  }
  const FuzzyStepInfo result = PredictStep(query.data(), y.data(), search);
  if (info != nullptr) *info = result;
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------------
// Blobs.

void EncodeModelSpec(const ModelSpec& spec, BlobWriter* w) {
  auto put_tags = [w](const std::vector<std::string>& tags,
                      const std::vector<EngineeringRange>& ranges) {
    w->PutU32(static_cast<uint32_t>(tags.size()));
    for (size_t i = 0; i < tags.size(); ++i) {
      w->PutString(tags[i]);
      w->PutF64(ranges[i].lo);
      w->PutF64(ranges[i].hi);
    }
  };
  put_tags(spec.output_tags, spec.output_ranges);
  put_tags(spec.input_tags, spec.input_ranges);
  put_tags(spec.disturbance_tags, spec.disturbance_ranges);
  w->PutI64(spec.ts_us);
  w->PutI32(spec.output_order);
  w->PutI32(spec.input_order);
  const RuleOptions& r = spec.rules;
  w->PutBool(r.quantization_step.has_value());
  w->PutF64(r.quantization_step.value_or(0.0));
  w->PutF64(r.alpha);
  w->PutBool(r.beta.has_value());
  w->PutF64(r.beta.value_or(0.0));
  w->PutU8(static_cast<uint8_t>(r.t_norm));
  w->PutF64(r.softmin_sharpness);
}

absl::Status DecodeModelSpec(BlobReader* r, ModelSpec* spec) {
  constexpr size_t kMaxTagBytes = 4096;
  ModelSpec s;
  auto get_tags = [r](const char* field, std::vector<std::string>* tags,
                      std::vector<EngineeringRange>* ranges) -> absl::Status {
    uint32_t count = 0;
    FMPC_RETURN_IF_ERROR(r->GetU32(field, &count));
    if (count > static_cast<uint32_t>(ModelSpec::kMaxTags)) {
      return absl::DataLossError(
          absl::StrCat(field, ": ", count, " tags exceeds ", ModelSpec::kMaxTags));
    }
    for (uint32_t i = 0; i < count; ++i) {
      std::string tag;
      EngineeringRange range;
      FMPC_RETURN_IF_ERROR(r->GetString(field, kMaxTagBytes, &tag));
      FMPC_RETURN_IF_ERROR(r->GetF64(field, &range.lo));
      FMPC_RETURN_IF_ERROR(r->GetF64(field, &range.hi));
      tags->push_back(std::move(tag));
      ranges->push_back(range);
    }
    return absl::OkStatus();
  };
  FMPC_RETURN_IF_ERROR(get_tags("spec.output_tags", &s.output_tags, &s.output_ranges));
  FMPC_RETURN_IF_ERROR(get_tags("spec.input_tags", &s.input_tags, &s.input_ranges));
  FMPC_RETURN_IF_ERROR(
      get_tags("spec.disturbance_tags", &s.disturbance_tags, &s.disturbance_ranges));
  FMPC_RETURN_IF_ERROR(r->GetI64("spec.ts_us", &s.ts_us));
  int32_t n = 0, m = 0;
  FMPC_RETURN_IF_ERROR(r->GetI32("spec.output_order", &n));
  FMPC_RETURN_IF_ERROR(r->GetI32("spec.input_order", &m));
  s.output_order = n;
  s.input_order = m;
  bool has_q = false, has_beta = false;
  double q = 0.0, beta = 0.0;
  uint8_t t_norm = 0;
  FMPC_RETURN_IF_ERROR(r->GetBool("spec.rules.has_quantization_step", &has_q));
  FMPC_RETURN_IF_ERROR(r->GetF64("spec.rules.quantization_step", &q));
  FMPC_RETURN_IF_ERROR(r->GetF64("spec.rules.alpha", &s.rules.alpha));
  FMPC_RETURN_IF_ERROR(r->GetBool("spec.rules.has_beta", &has_beta));
  FMPC_RETURN_IF_ERROR(r->GetF64("spec.rules.beta", &beta));
  FMPC_RETURN_IF_ERROR(r->GetU8("spec.rules.t_norm", &t_norm));
  FMPC_RETURN_IF_ERROR(r->GetF64("spec.rules.softmin_sharpness", &s.rules.softmin_sharpness));
  if (has_q) s.rules.quantization_step = q;
  if (has_beta) s.rules.beta = beta;
  s.rules.t_norm = static_cast<TNorm>(t_norm);
  if (absl::Status st = s.Validate(); !st.ok()) {
    return absl::DataLossError(absl::StrCat("spec: stored model is invalid: ", st.message()));
  }
  *spec = std::move(s);
  return absl::OkStatus();
}

std::string RawRuleSet::EncodeBlob() const {
  BlobWriter w(kBlobMagic, kBlobVersion);
  if (!data_) return w.Finish();
  const Data& d = *data_;
  EncodeModelSpec(d.spec, &w);
  w.PutU32(static_cast<uint32_t>(d.dim));
  w.PutU32(static_cast<uint32_t>(d.ny));
  w.PutDoubles(d.params.alpha);
  w.PutDoubles(d.params.beta);
  w.PutU8(static_cast<uint8_t>(d.params.t_norm));
  w.PutF64(d.params.softmin_sharpness);
  w.PutU64(static_cast<uint64_t>(d.size()));
  w.PutDoubles(d.antecedents);
  w.PutDoubles(d.consequents);
  w.PutDoubles(d.spreads);
  w.PutU32s(d.counts);
  return w.Finish();
}

absl::StatusOr<RawRuleSet> RawRuleSet::DecodeBlob(std::string_view blob) {
  FMPC_ASSIGN_OR_RETURN(BlobReader r, BlobReader::Open(blob, kBlobMagic, 1, kBlobVersion));
  auto d = std::make_unique<Data>();
  FMPC_RETURN_IF_ERROR(DecodeModelSpec(&r, &d->spec));
  uint32_t dim = 0, ny = 0;
  FMPC_RETURN_IF_ERROR(r.GetU32("dim", &dim));
  FMPC_RETURN_IF_ERROR(r.GetU32("ny", &ny));
  if (dim != static_cast<uint32_t>(d->spec.antecedent_dim()) ||
      ny != static_cast<uint32_t>(d->spec.ny())) {
    return absl::DataLossError(absl::StrCat("dim, ny: ", dim, ", ", ny, " do not match the spec's ",
                                            d->spec.antecedent_dim(), ", ", d->spec.ny()));
  }
  d->dim = static_cast<int>(dim);
  d->ny = static_cast<int>(ny);
  FMPC_RETURN_IF_ERROR(r.GetDoubles("params.alpha", dim, &d->params.alpha));
  FMPC_RETURN_IF_ERROR(r.GetDoubles("params.beta", dim, &d->params.beta));
  uint8_t t_norm = 0;
  FMPC_RETURN_IF_ERROR(r.GetU8("params.t_norm", &t_norm));
  FMPC_RETURN_IF_ERROR(r.GetF64("params.softmin_sharpness", &d->params.softmin_sharpness));
  d->params.t_norm = static_cast<TNorm>(t_norm);
  RuleOptions check;
  check.t_norm = d->params.t_norm;
  check.softmin_sharpness = d->params.softmin_sharpness;
  if (d->params.alpha.size() != dim || d->params.beta.size() != dim || !check.Validate().ok() ||
      !CheckFiniteVector(d->params.alpha, "alpha", true).ok() ||
      !CheckFiniteVector(d->params.beta, "beta", true).ok()) {
    return absl::DataLossError("params: stored fuzzy parameters are invalid");
  }
  uint64_t n = 0;
  FMPC_RETURN_IF_ERROR(r.GetU64("rule_count", &n));
  if (n == 0 || n > static_cast<uint64_t>(kMaxRules)) {
    return absl::DataLossError(
        absl::StrCat("rule_count: must be in [1, ", kMaxRules, "], got ", n));
  }
  const size_t un = static_cast<size_t>(n);
  FMPC_RETURN_IF_ERROR(r.GetDoubles("antecedents", un * dim, &d->antecedents));
  FMPC_RETURN_IF_ERROR(r.GetDoubles("consequents", un * ny, &d->consequents));
  FMPC_RETURN_IF_ERROR(r.GetDoubles("spreads", un * ny, &d->spreads));
  FMPC_RETURN_IF_ERROR(r.GetU32s("counts", un, &d->counts));
  FMPC_RETURN_IF_ERROR(r.ExpectEnd());
  if (d->antecedents.size() != un * dim || d->consequents.size() != un * ny ||
      d->spreads.size() != un * ny || d->counts.size() != un) {
    return absl::DataLossError("rules: array lengths do not match rule_count");
  }
  if (!CheckFiniteVector(d->antecedents, "antecedents", false).ok() ||
      !CheckFiniteVector(d->consequents, "consequents", false).ok() ||
      !CheckFiniteVector(d->spreads, "spreads", true).ok() ||
      std::find(d->counts.begin(), d->counts.end(), 0u) != d->counts.end()) {
    return absl::DataLossError("rules: non-finite value or zero count");
  }
  return Finish(std::move(d), /*reorder=*/false);
}

}  // namespace fmpc
