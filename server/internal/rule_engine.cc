#include "server/internal/rule_engine.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "core/fractal/fractal_dimension.h"
#include "core/fractal/fractal_options.h"
#include "core/fractal/fractal_predictor.h"
#include "core/fractal/fractal_reducer.h"
#include "core/fractal/fractal_rule_set.h"
#include "core/fractal/hybrid_predictor.h"
#include "core/fractal/incremental_rules.h"
#include "core/rules/model_spec.h"
#include "core/rules/raw_rule_predictor.h"
#include "core/rules/raw_rule_set.h"
#include "core/timeseries/scaling.h"
#include "core/timeseries/time_grid.h"

namespace fmpc::internal {
namespace {

using fmpc::v1::ModelSpec;

int64_t ToMicros(double seconds) { return std::llround(seconds * 1e6); }

// Only outputs and inputs enter the rules and the window (measured disturbances are carried in
// the spec but neither R1 nor R2 uses them yet), so a missing disturbance tag never blocks.
fmpc::ModelSpec ToCoreSpec(const ModelSpec& spec) {
  fmpc::ModelSpec core;
  for (const auto& t : spec.outputs()) {
    core.output_tags.push_back(t.tag());
    core.output_ranges.push_back({t.range_lo(), t.range_hi()});
  }
  for (const auto& t : spec.inputs()) {
    core.input_tags.push_back(t.tag());
    core.input_ranges.push_back({t.range_lo(), t.range_hi()});
  }
  core.ts_us = ToMicros(spec.sample_period_s());
  core.output_order = spec.output_order();
  core.input_order = spec.input_order();
  if (spec.fractal().quantization() > 0.0) {
    core.rules.quantization_step = spec.fractal().quantization();
  }
  core.rules.alpha = spec.fractal().noise_half_width();
  switch (spec.t_norm()) {
    case fmpc::v1::TNORM_PRODUCT:
      core.rules.t_norm = fmpc::TNorm::kProduct;
      break;
    case fmpc::v1::TNORM_SOFT_MIN:
      core.rules.t_norm = fmpc::TNorm::kSoftMin;
      break;
    default:
      core.rules.t_norm = fmpc::TNorm::kMin;
  }
  // The proto gives a temperature; the core's soft-min takes its inverse, a sharpness.
  const double temperature = spec.fractal().soft_min_temperature();
  if (temperature > 0.0) core.rules.softmin_sharpness = std::clamp(1.0 / temperature, 1.0, 1000.0);
  return core;
}

constexpr double kDefaultContextBand = 0.1;

double ContextBand(const ModelSpec& spec) {
  if (spec.predictor() != fmpc::v1::PREDICTOR_VARIANT_CONTEXT) return 0.0;
  return spec.fractal().context_band() > 0.0 ? spec.fractal().context_band()
                                             : kDefaultContextBand;
}

// Resamples the first `num_tags` entries of `points` onto the model's grid.
absl::StatusOr<std::vector<AlignedSegment>> Align(const ModelSpec& spec,
                                                  const std::vector<TagPoints>& points,
                                                  int num_tags, int64_t min_rows,
                                                  int64_t* samples_used) {
  std::size_t total = 0;
  for (int t = 0; t < num_tags; ++t) total += points[static_cast<std::size_t>(t)].timestamp_us.size();
  if (total == 0) {
    return absl::FailedPreconditionError(
        "history: no GOOD/UNCERTAIN samples of the model's tags in the range");
  }
  std::unique_ptr<fmpc::Sample[]> samples(new fmpc::Sample[std::max<std::size_t>(total, 1)]);
  std::size_t k = 0;
  for (int t = 0; t < num_tags; ++t) {
    const TagPoints& p = points[static_cast<std::size_t>(t)];
    for (std::size_t i = 0; i < p.timestamp_us.size(); ++i, ++k) {
      samples[k].tag = t;
      samples[k].timestamp_us = p.timestamp_us[i];
      samples[k].value = p.value[i];
      samples[k].quality = static_cast<fmpc::Quality>(std::clamp(p.quality[i], 0, 2));
    }
  }
  GridOptions options;
  options.ts_us = ToMicros(spec.sample_period_s());
  options.max_hold_us = ToMicros(spec.fractal().max_hold_s() > 0.0
                                     ? spec.fractal().max_hold_s()
                                     : 3.0 * spec.sample_period_s());
  options.min_segment_rows = min_rows;
  AlignmentSummary summary;
  FMPC_ASSIGN_OR_RETURN(
      std::vector<AlignedSegment> segments,
      AlignToGrid(std::span<const fmpc::Sample>(samples.get(), total), num_tags, options,
                  &summary));
  if (samples_used != nullptr) *samples_used = summary.samples_in - summary.bad;
  return segments;
}

// The grid holds each tag's last value for up to max_hold past its newest sample, so a
// segment's last rows can be held values rather than measurements: rules built on them would
// claim the plant sat still at the end of the data (3 such rules per segment at the default
// hold). For rule building those rows are trimmed, back to the newest instant at which every tag
// has a real sample; windows keep the hold (there the input stamped at t_{k−1} must reach t_k).
void TrimTrailingHold(const std::vector<TagPoints>& points, int num_tags, int64_t min_rows,
                      std::vector<AlignedSegment>* segments) {
  for (AlignedSegment& seg : *segments) {
    if (seg.rows() == 0) continue;
    const int64_t end = seg.time_us(seg.rows() - 1);
    int64_t newest_common = end;
    for (int t = 0; t < num_tags; ++t) {
      const std::vector<int64_t>& ts = points[static_cast<std::size_t>(t)].timestamp_us;
      auto it = std::upper_bound(ts.begin(), ts.end(), end);
      newest_common = it == ts.begin() ? seg.start_us - 1 : std::min(newest_common, *(it - 1));
    }
    const int64_t keep =
        newest_common < seg.start_us ? 0 : (newest_common - seg.start_us) / seg.ts_us + 1;
    if (keep < seg.rows()) seg.values.conservativeResize(keep, Eigen::NoChange);
  }
  segments->erase(std::remove_if(segments->begin(), segments->end(),
                                 [min_rows](const AlignedSegment& s) { return s.rows() < min_rows; }),
                  segments->end());
}

}  // namespace

absl::StatusOr<BuiltRuleSet> BuildRules(const ModelSpec& spec, int mode,
                                        const std::vector<TagPoints>& points,
                                        const BuildProgress& progress) {
  const fmpc::ModelSpec core = ToCoreSpec(spec);
  FMPC_RETURN_IF_ERROR(core.Validate());
  const int ny = core.ny();
  const int nu = core.nu();
  const int lag = std::max(core.output_order, core.input_order);
  auto cancelled = [] { return absl::CancelledError("rebuild: cancelled by the client"); };

  if (!progress(fmpc::v1::REBUILD_PHASE_RESAMPLING, 0.0, "resampling onto the Ts grid")) {
    return cancelled();
  }
  BuiltRuleSet out;
  FMPC_ASSIGN_OR_RETURN(std::vector<AlignedSegment> segments,
                        Align(spec, points, ny + nu, lag + 2, &out.samples_used));
  TrimTrailingHold(points, ny + nu, lag + 2, &segments);
  out.segments = static_cast<int64_t>(segments.size());
  if (segments.empty()) {
    return absl::FailedPreconditionError(absl::StrCat(
        "history: no gap-free stretch of at least ", lag + 2,
        " sample periods where every output and input tag has GOOD/UNCERTAIN data"));
  }
  if (!progress(fmpc::v1::REBUILD_PHASE_RESAMPLING, 1.0,
                absl::StrCat(out.segments, " segments"))) {
    return cancelled();
  }

  if (!progress(fmpc::v1::REBUILD_PHASE_RULES, 0.0, "building R1")) return cancelled();
  RawRuleBuildSummary raw_summary;
  absl::StatusOr<RawRuleSet> raw = RawRuleSet::Build(core, segments, &raw_summary);
  if (!raw.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat("history: cannot build R1: ", raw.status().message()));
  }
  out.raw_rule_count = raw->size();
  out.r_memory_bytes = static_cast<int64_t>(raw->MemoryBytes());
  out.r_blob = raw->EncodeBlob();
  if (!progress(fmpc::v1::REBUILD_PHASE_RULES, 0.5, absl::StrCat(out.raw_rule_count, " raw rules"))) {
    return cancelled();
  }
  std::vector<ScaledSegment> scaled;
  scaled.reserve(segments.size());
  for (const AlignedSegment& seg : segments) {
    ScaledSegment s;
    s.y.resize(seg.rows(), ny);
    s.u.resize(seg.rows(), nu);
    for (int c = 0; c < ny; ++c) {
      for (int64_t r = 0; r < seg.rows(); ++r) s.y(r, c) = Scale(seg.values(r, c), core.output_ranges[static_cast<std::size_t>(c)]);
    }
    for (int c = 0; c < nu; ++c) {
      for (int64_t r = 0; r < seg.rows(); ++r) s.u(r, c) = Scale(seg.values(r, ny + c), core.input_ranges[static_cast<std::size_t>(c)]);
    }
    scaled.push_back(std::move(s));
  }
  IncrementalLayout layout;
  layout.ny = ny;
  layout.nu = nu;
  layout.n = core.output_order;
  layout.m = core.input_order;
  absl::StatusOr<IncrementalRules> r2 = ExtractIncrementalRules(scaled, layout);
  if (!r2.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat("history: cannot build R2: ", r2.status().message()));
  }
  out.incremental_rule_count = r2->size();
  if (!progress(fmpc::v1::REBUILD_PHASE_RULES, 1.0,
                absl::StrCat(out.incremental_rule_count, " incremental rules"))) {
    return cancelled();
  }

  if (!progress(fmpc::v1::REBUILD_PHASE_FRACTAL, 0.0, "tau")) return cancelled();
  FractalOptions fo;
  fo.mode = mode == fmpc::v1::SIMILARITY_MODE_OUTPUTS ? SimilarityMode::kOutputs
                                                       : SimilarityMode::kJoint;
  fo.epsilon = spec.fractal().epsilon();
  fo.eta = spec.fractal().eta();
  fo.positive_scale_only = spec.fractal().positive_scale_only();
  if (spec.fractal().quantization() > 0.0) fo.control_quantum = spec.fractal().quantization();
  // The input-level context acts in χ only: banding τ by it as well keeps ~40 % more
  // representatives on the CSTR (|S| 1032 vs 731) and lost Fig. 7 IAE (0.608 vs 0.587, in
  // process), so S is built unbanded as in the in-process tuning (docs/CONTROL.md).
  fo.context_band = 0.0;
  FMPC_RETURN_IF_ERROR(fo.Validate());
  ReductionSummary reduction;
  FMPC_ASSIGN_OR_RETURN(FractalRuleSet s, ReduceRules(*r2, fo, &reduction));
  out.fractal_rule_count = s.size();
  out.quiescent_rule_count = std::count(s.quiescent.begin(), s.quiescent.end(), uint8_t{1});
  out.fractal_dimension = ComputeFractalDimension(s).overall.dimension;
  out.s_memory_bytes = s.bytes();
  out.s_blob = EncodeFractalRuleSet(s);
  if (!progress(fmpc::v1::REBUILD_PHASE_FRACTAL, 1.0,
                absl::StrCat(out.fractal_rule_count, " representatives"))) {
    return cancelled();
  }
  return out;
}

absl::StatusOr<std::shared_ptr<const Predictor>> MakeRulePredictor(const ModelSpec& spec,
                                                                   absl::string_view r_blob,
                                                                   absl::string_view s_blob) {
  if (spec.predictor() == fmpc::v1::PREDICTOR_VARIANT_RAW) {
    FMPC_ASSIGN_OR_RETURN(RawRuleSet raw,
                          RawRuleSet::DecodeBlob(std::string_view(r_blob.data(), r_blob.size())));
    return std::shared_ptr<const Predictor>(std::make_shared<RawRulePredictor>(std::move(raw)));
  }
  FMPC_ASSIGN_OR_RETURN(FractalRuleSet set, DecodeFractalRuleSet(std::string_view(
                                                s_blob.data(), s_blob.size())));
  EngineeringRanges ranges;
  ranges.y_lo.resize(spec.outputs_size());
  ranges.y_hi.resize(spec.outputs_size());
  ranges.u_lo.resize(spec.inputs_size());
  ranges.u_hi.resize(spec.inputs_size());
  for (int i = 0; i < spec.outputs_size(); ++i) {
    ranges.y_lo[i] = spec.outputs(i).range_lo();
    ranges.y_hi[i] = spec.outputs(i).range_hi();
  }
  for (int i = 0; i < spec.inputs_size(); ++i) {
    ranges.u_lo[i] = spec.inputs(i).range_lo();
    ranges.u_hi[i] = spec.inputs(i).range_hi();
  }
  ChiOptions chi;
  chi.variant = spec.predictor() == fmpc::v1::PREDICTOR_VARIANT_AVERAGE ? ChiVariant::kAverage
                                                                        : ChiVariant::kLocalLinear;
  chi.context_width = ContextBand(spec);
  if (chi.context_width > 0.0) chi.context_filter = spec.fractal().context_filter();
  chi.neighbors = spec.fractal().neighbors();
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<FractalRulePredictor> fractal,
                        FractalRulePredictor::Create(std::move(set), ranges, chi));
  if (spec.predictor() != fmpc::v1::PREDICTOR_VARIANT_HYBRID) {
    return std::shared_ptr<const Predictor>(std::move(fractal));
  }
  FMPC_ASSIGN_OR_RETURN(RawRuleSet raw,
                        RawRuleSet::DecodeBlob(std::string_view(r_blob.data(), r_blob.size())));
  FMPC_ASSIGN_OR_RETURN(
      std::unique_ptr<HybridRulePredictor> hybrid,
      HybridRulePredictor::Create(std::make_shared<RawRulePredictor>(std::move(raw)),
                                  std::shared_ptr<const Predictor>(std::move(fractal))));
  return std::shared_ptr<const Predictor>(std::move(hybrid));
}

int64_t WindowReadSpanUs(const ModelSpec& spec) {
  const int lag = std::max(spec.output_order(), spec.input_order());
  const double hold = spec.fractal().max_hold_s() > 0.0 ? spec.fractal().max_hold_s()
                                                        : 3.0 * spec.sample_period_s();
  return ToMicros((lag + 3) * spec.sample_period_s() + hold);
}

absl::StatusOr<History> WindowFromPoints(const ModelSpec& spec,
                                         const std::vector<TagPoints>& points, int64_t* end_us) {
  const int ny = spec.outputs_size();
  const int nu = spec.inputs_size();
  const int n = spec.output_order();
  const int m = spec.input_order();
  for (int t = 0; t < ny + nu; ++t) {
    if (points[static_cast<std::size_t>(t)].timestamp_us.empty()) {
      const std::string& tag = t < ny ? spec.outputs(t).tag() : spec.inputs(t - ny).tag();
      return absl::FailedPreconditionError(
          absl::StrCat("window: no recent GOOD/UNCERTAIN samples of tag '", tag, "'"));
    }
  }
  const int64_t rows_needed = std::max(n, m) + 1;
  FMPC_ASSIGN_OR_RETURN(std::vector<AlignedSegment> segments,
                        Align(spec, points, ny + nu, rows_needed, nullptr));
  if (segments.empty()) {
    return absl::FailedPreconditionError(absl::StrCat(
        "window: the historian holds fewer than ", rows_needed,
        " consecutive sample periods where every output and input tag has a value"));
  }
  // Sample k is the grid instant of the newest output sample: the grid's last-value hold may
  // run past it, and those held rows are not measurements.
  int64_t newest = 0;
  for (int t = 0; t < ny; ++t) {
    newest = std::max(newest, points[static_cast<std::size_t>(t)].timestamp_us.back());
  }
  const AlignedSegment* found = nullptr;
  int64_t k = -1;
  for (auto it = segments.rbegin(); it != segments.rend(); ++it) {
    if (it->start_us > newest) continue;
    found = &*it;
    k = std::min<int64_t>(it->rows() - 1, (newest - it->start_us) / it->ts_us);
    break;
  }
  if (found == nullptr || k < std::max(n, m)) {
    return absl::FailedPreconditionError(absl::StrCat(
        "window: fewer than ", rows_needed,
        " consecutive sample periods up to the newest output sample where every output and "
        "input tag has a value"));
  }
  const AlignedSegment& last = *found;
  History h;
  h.y.resize(ny, n + 1);
  h.u.resize(nu, m);
  for (int j = 0; j <= n; ++j) {
    for (int r = 0; r < ny; ++r) h.y(r, j) = last.values(k - n + j, r);
  }
  // u_{k−m} … u_{k−1}: row k−1 holds the input applied during [k−1, k), as in the rules.
  for (int j = 0; j < m; ++j) {
    for (int c = 0; c < nu; ++c) h.u(c, j) = last.values(k - m + j, ny + c);
  }
  if (end_us != nullptr) *end_us = last.time_us(k);
  return h;
}

}  // namespace fmpc::internal
