#include "core/model/model_pipeline.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/base/status_macros.h"
#include "core/fractal/fractal_dimension.h"
#include "core/fractal/fractal_reducer.h"
#include "core/fractal/fractal_rule_set.h"
#include "core/fractal/hybrid_predictor.h"
#include "core/fractal/incremental_rules.h"
#include "core/model/arx.h"
#include "core/model/noise.h"
#include "core/model/orders.h"
#include "core/model/supported_predictor.h"
#include "core/rules/raw_rule_predictor.h"
#include "core/rules/raw_rule_set.h"
#include "core/timeseries/scaling.h"

namespace fmpc {
namespace {

absl::Status Cancelled() { return absl::CancelledError("rebuild: cancelled by the client"); }

// Resamples the samples of every model tag (outputs, inputs) onto the model's grid.
absl::StatusOr<std::vector<AlignedSegment>> Align(const ModelDefinition& definition,
                                                  std::span<const TagSamples> samples,
                                                  int64_t min_rows, int64_t* samples_used) {
  std::vector<Sample> flat;
  std::size_t total = 0;
  for (const TagSamples& t : samples) total += t.timestamp_us.size();
  if (total == 0) {
    return absl::FailedPreconditionError(
        "history: no GOOD/UNCERTAIN samples of the model's tags in the range");
  }
  flat.reserve(total);
  for (std::size_t t = 0; t < samples.size(); ++t) {
    const TagSamples& p = samples[t];
    for (std::size_t i = 0; i < p.timestamp_us.size(); ++i) {
      flat.push_back(Sample{static_cast<int>(t), p.timestamp_us[i], p.value[i], p.quality[i]});
    }
  }
  GridOptions options;
  options.ts_us = definition.spec.ts_us;
  options.max_hold_us = definition.max_hold_us;
  options.min_segment_rows = min_rows;
  AlignmentSummary summary;
  FMPC_ASSIGN_OR_RETURN(std::vector<AlignedSegment> segments,
                        AlignToGrid(flat, static_cast<int>(samples.size()), options, &summary));
  if (samples_used != nullptr) *samples_used = summary.samples_in - summary.bad;
  return segments;
}

// The grid holds each tag's last value for up to max_hold past its newest sample, so a
// segment's last rows can be held values rather than measurements: rules built on them would
// claim the plant sat still at the end of the data (3 such rules per segment at the default
// hold). For rule building those rows are trimmed, back to the newest instant at which every tag
// has a real sample; windows keep the hold (there the input stamped at t_{k−1} must reach t_k).
void TrimTrailingHold(std::span<const TagSamples> samples, int64_t min_rows,
                      std::vector<AlignedSegment>* segments) {
  for (AlignedSegment& seg : *segments) {
    if (seg.rows() == 0) continue;
    const int64_t end = seg.time_us(seg.rows() - 1);
    int64_t newest_common = end;
    for (const TagSamples& t : samples) {
      const std::vector<int64_t>& ts = t.timestamp_us;
      auto it = std::upper_bound(ts.begin(), ts.end(), end);
      newest_common = it == ts.begin() ? seg.start_us - 1 : std::min(newest_common, *(it - 1));
    }
    const int64_t keep =
        newest_common < seg.start_us ? 0 : (newest_common - seg.start_us) / seg.ts_us + 1;
    if (keep < seg.rows()) seg.values.conservativeResize(keep, Eigen::NoChange);
  }
  std::erase_if(*segments, [min_rows](const AlignedSegment& s) { return s.rows() < min_rows; });
}

// INVALID_ARGUMENT unless `samples` holds one entry per output and input tag.
absl::Status CheckSampleCount(const ModelDefinition& definition,
                              std::span<const TagSamples> samples) {
  if (static_cast<int>(samples.size()) == definition.ny() + definition.nu()) {
    return absl::OkStatus();
  }
  return absl::InvalidArgumentError(
      absl::StrCat("samples: expected one entry per output and input tag (",
                   definition.ny() + definition.nu(), "), got ", samples.size()));
}

// The samples on the Ts grid as data to fit on: segments of at least `min_rows`, the trailing
// held rows trimmed. `samples_used` (may be null) as Align's.
absl::StatusOr<std::vector<AlignedSegment>> FitSegments(const ModelDefinition& definition,
                                                        std::span<const TagSamples> samples,
                                                        int64_t min_rows, int64_t* samples_used) {
  FMPC_RETURN_IF_ERROR(CheckSampleCount(definition, samples));
  FMPC_ASSIGN_OR_RETURN(std::vector<AlignedSegment> segments,
                        Align(definition, samples, min_rows, samples_used));
  TrimTrailingHold(samples, min_rows, &segments);
  return segments;
}

// Outputs and inputs of each segment in scaled units, as R2 wants them.
std::vector<ScaledSegment> ScaleSegments(const ModelSpec& spec,
                                         const std::vector<AlignedSegment>& segments) {
  const int ny = spec.ny();
  const int nu = spec.nu();
  std::vector<ScaledSegment> scaled;
  scaled.reserve(segments.size());
  for (const AlignedSegment& seg : segments) {
    ScaledSegment s;
    s.y = ScaleColumns(seg.values.leftCols(ny), spec.output_ranges);
    s.u = ScaleColumns(seg.values.middleCols(ny, nu), spec.input_ranges);
    scaled.push_back(std::move(s));
  }
  return scaled;
}

// R1 from the segments into `out`.
absl::Status BuildRaw(const ModelSpec& spec, const std::vector<AlignedSegment>& segments,
                      BuiltModel* out) {
  absl::StatusOr<RawRuleSet> raw = RawRuleSet::Build(spec, segments);
  if (!raw.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat("history: cannot build R1: ", raw.status().message()));
  }
  out->statistics.raw_rule_count = raw->size();
  out->statistics.r_memory_bytes = static_cast<int64_t>(raw->MemoryBytes());
  out->encodings.r_blob = raw->EncodeBlob();
  return absl::OkStatus();
}

// For ModelDefinition::eta_from_noise: raises `definition`'s η to the norm that 90 % of
// increment vectors h made of noise alone stay below — h holds n·ny output increments, each of
// noise √2 σ̂ (σ̂ the largest output's, noise.h), so ‖h‖/(√2 σ̂) is χ-distributed with n·ny degrees
// of freedom (its 90th percentile by the Wilson–Hilferty approximation). Returns what it did,
// for the build's note ("" when off).
std::string NoiseFloor(const std::vector<AlignedSegment>& fit, ModelDefinition* definition) {
  if (!definition->eta_from_noise) return "";
  const std::vector<double> sigma = EstimateOutputNoise(definition->spec, fit);
  size_t worst = 0;
  for (size_t r = 1; r < sigma.size(); ++r) {
    if (sigma[r] > sigma[worst]) worst = r;
  }
  const double dof = std::max(1, definition->spec.output_order * definition->spec.ny());
  constexpr double kZ90 = 1.2816;  // standard normal 90th percentile
  const double c = 2.0 / (9.0 * dof);
  const double chi90 = std::sqrt(dof * std::pow(1.0 - c + kZ90 * std::sqrt(c), 3.0));
  const double eta = std::max(definition->reduction.eta, std::sqrt(2.0) * sigma[worst] * chi90);
  definition->reduction.eta = eta;
  return absl::StrFormat("measurement noise %.3g %% of span (%s), eta %.3g", 100.0 * sigma[worst],
                         definition->spec.output_tags[worst], eta);
}

// S = τ{R2} into `out`.
absl::Status BuildFractal(const ModelDefinition& definition, const IncrementalRules& r2,
                          BuiltModel* out) {
  ReductionSummary reduction;
  FMPC_ASSIGN_OR_RETURN(FractalRuleSet s, ReduceRules(r2, definition.reduction, &reduction));
  out->statistics.fractal_rule_count = s.size();
  out->statistics.quiescent_rule_count =
      std::count(s.quiescent.begin(), s.quiescent.end(), uint8_t{1});
  out->statistics.fractal_dimension = ComputeFractalDimension(s).overall.dimension;
  out->statistics.s_memory_bytes = s.bytes();
  out->encodings.s_blob = EncodeFractalRuleSet(s);
  return absl::OkStatus();
}

bool Report(const BuildProgress& progress, BuildPhase phase, double fraction,
            const std::string& message) {
  return !progress || progress(phase, fraction, message);
}

int64_t Rows(const std::vector<AlignedSegment>& segments) {
  int64_t rows = 0;
  for (const AlignedSegment& s : segments) rows += s.rows();
  return rows;
}

// The network's centres and anchor, chosen by an inner validation: each candidate is fitted on
// the older 75 % of the fit rows and scored on the rest (the worse of its free-run and N0-step
// errors, worst output, % of span, the measures the gate compares); the best is refitted on all
// of them. One candidate is a single local model fully anchored — the ARX — so the choice is
// never worse than the baseline on the inner hold-out.
absl::StatusOr<LocalModelNetworkOptions> ChooseNetwork(const ModelDefinition& definition,
                                                       const std::vector<AlignedSegment>& fit) {
  LocalModelNetworkOptions given = definition.lmn;
  given.max_horizon = definition.max_horizon;
  if (!given.choose_structure) return given;
  const HoldoutSplit inner = SplitHoldout(fit, kNetworkInnerHoldout, definition.lag() + 2);
  if (inner.held_out.empty() || inner.fit.empty()) return given;
  ValidationOptions scoring = definition.validation;
  scoring.max_call_horizon = given.max_horizon;
  LocalModelNetworkOptions best = given;
  double best_score = std::numeric_limits<double>::infinity();
  for (int centers : {1, 4, 8, 16}) {
    for (double anchor : {0.3, 1.0}) {
      LocalModelNetworkOptions candidate = given;
      candidate.centers = centers;
      candidate.anchor = anchor;
      absl::StatusOr<LocalModelNetwork> net =
          LocalModelNetwork::Fit(definition.spec, inner.fit, candidate);
      if (!net.ok()) continue;
      const PredictorScore score = ScorePredictor(*net, inner.held_out, definition.spec, scoring);
      const double worst = std::max(score.worst_pct.free_run, score.worst_pct.horizon);
      if (worst < best_score) {
        best_score = worst;
        best = candidate;
      }
    }
  }
  return best;
}

// The ARX baseline and the local model network, fitted on the same rows as the rules, into
// `out`.
absl::Status BuildLinearModels(const ModelDefinition& definition,
                               const std::vector<AlignedSegment>& fit, BuiltModel* out) {
  FMPC_ASSIGN_OR_RETURN(LinearPredictor arx, FitArx(definition.spec, fit));
  out->encodings.arx_blob = EncodeArx(arx);
  FMPC_ASSIGN_OR_RETURN(LocalModelNetworkOptions options, ChooseNetwork(definition, fit));
  FMPC_ASSIGN_OR_RETURN(LocalModelNetwork lmn,
                        LocalModelNetwork::Fit(definition.spec, fit, options));
  out->statistics.network_centers = lmn.centers();
  out->statistics.network_anchor = options.anchor;
  out->encodings.lmn_blob = lmn.Encode();
  return absl::OkStatus();
}

// kAuto: scores every candidate on the held-out segments and serves the best (the worse of its
// free-run and N0-step errors, worst output); the report's model score is the chosen one's and
// its note lists them all.
absl::Status ChooseServed(const ModelDefinition& definition, const HoldoutSplit& split,
                          const ValidationOptions& options, BuiltModel* out) {
  std::vector<PredictorScore> scores;
  std::vector<double> worst;
  std::string listed;
  for (PredictorKind kind : kAutoCandidates) {
    ModelDefinition candidate = definition;
    candidate.predictor = kind;
    FMPC_ASSIGN_OR_RETURN(std::shared_ptr<const Predictor> p,
                          MakePredictor(candidate, out->encodings));
    scores.push_back(ScorePredictor(*p, split.held_out, definition.spec, options));
    worst.push_back(std::max(scores.back().worst_pct.free_run, scores.back().worst_pct.horizon));
    absl::StrAppend(&listed, listed.empty() ? "" : ", ", PredictorKindName(kind), " ",
                    std::isinf(worst.back()) ? std::string("diverged")
                                             : absl::StrFormat("%.3g %%", worst.back()));
  }
  // The ARX (the last candidate) serves unless another beats it by kAutoMargin: one hold-out
  // is a small sample, and a richer model that is only a little better on it is as likely to be
  // worse on the next run.
  size_t pick = scores.size() - 1;
  for (size_t i = 0; i + 1 < scores.size(); ++i) {
    if (worst[i] < (1.0 - kAutoMargin) * worst.back() && worst[i] + kGateFloorPct < worst[pick]) {
      pick = i;
    }
  }
  out->encodings.served = kAutoCandidates[pick];
  out->validation.model = scores[pick];
  out->validation.note =
      absl::StrCat("auto: serves ", PredictorKindName(out->encodings.served),
                   " (worse of free run and N0-step, worst output: ", listed, ")");
  return absl::OkStatus();
}

// Scores the new predictor, the ARX and the incumbent on the held-out segments.
absl::Status ScoreHoldout(const ModelDefinition& definition, const HoldoutSplit& split,
                          const Predictor* incumbent, BuiltModel* out) {
  ValidationReport& report = out->validation;
  report.fit_rows = Rows(split.fit);
  report.holdout_rows = Rows(split.held_out);
  report.horizon = definition.validation.horizon;
  if (split.held_out.empty()) {
    if (definition.predictor == PredictorKind::kAuto) {
      out->encodings.served = PredictorKind::kLocalModelNetwork;
    }
    report.note = definition.validation.holdout_fraction == 0.0
                      ? "not validated: holdout_fraction is 0"
                      : "not validated: too little data to hold a window out";
    return absl::OkStatus();
  }
  report.holdout_from_us = split.held_out.front().start_us;
  ValidationOptions options = definition.validation;
  options.max_call_horizon = std::min(options.max_call_horizon, definition.max_horizon);
  const ModelSpec& spec = definition.spec;
  if (definition.predictor == PredictorKind::kAuto) {
    FMPC_RETURN_IF_ERROR(ChooseServed(definition, split, options, out));
  } else {
    FMPC_ASSIGN_OR_RETURN(std::shared_ptr<const Predictor> model,
                          MakePredictor(definition, out->encodings));
    report.model = ScorePredictor(*model, split.held_out, spec, options);
  }
  FMPC_ASSIGN_OR_RETURN(LinearPredictor arx, DecodeArx(out->encodings.arx_blob, spec));
  report.arx = ScorePredictor(arx, split.held_out, spec, options);
  if (incumbent != nullptr) {
    report.has_active = true;
    report.active = ScorePredictor(*incumbent, split.held_out, spec, options);
  }
  report.validated = true;
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<OrdersChoice> ChooseOrdersFromHistory(const ModelDefinition& definition,
                                                     std::span<const TagSamples> samples,
                                                     const OrdersOptions& options) {
  // A segment must hold the longest window tried and a step.
  const int64_t min_rows = options.max_delay + options.extra_input_lags + 3;
  FMPC_ASSIGN_OR_RETURN(std::vector<AlignedSegment> segments,
                        FitSegments(definition, samples, min_rows, nullptr));
  return ChooseOrders(definition.spec, segments, options);
}

absl::StatusOr<BuiltModel> BuildModel(const ModelDefinition& definition,
                                      std::span<const TagSamples> samples,
                                      const BuildProgress& progress, const Predictor* incumbent) {
  FMPC_RETURN_IF_ERROR(definition.Validate());
  FMPC_RETURN_IF_ERROR(CheckSampleCount(definition, samples));
  if (!Report(progress, BuildPhase::kResampling, 0.0, "resampling onto the Ts grid")) {
    return Cancelled();
  }
  const int64_t min_rows = definition.lag() + 2;
  int64_t samples_used = 0;
  FMPC_ASSIGN_OR_RETURN(std::vector<AlignedSegment> segments,
                        FitSegments(definition, samples, min_rows, &samples_used));
  if (segments.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat("history: no gap-free stretch of at least ", min_rows,
                     " sample periods where every output and input tag has GOOD/UNCERTAIN data"));
  }
  if (!Report(progress, BuildPhase::kResampling, 1.0, absl::StrCat(segments.size(), " segments"))) {
    return Cancelled();
  }
  FMPC_ASSIGN_OR_RETURN(BuiltModel built, BuildModelFromSegments(definition, std::move(segments),
                                                                 progress, incumbent));
  built.statistics.samples_used = samples_used;
  return built;
}

absl::StatusOr<BuiltModel> BuildModelFromSegments(const ModelDefinition& definition,
                                                  std::vector<AlignedSegment> segments,
                                                  const BuildProgress& progress,
                                                  const Predictor* incumbent) {
  FMPC_RETURN_IF_ERROR(definition.Validate());
  const ModelSpec& spec = definition.spec;
  BuiltModel out;
  out.statistics.segments = static_cast<int64_t>(segments.size());
  const HoldoutSplit split = SplitHoldout(
      std::move(segments), definition.validation.holdout_fraction, definition.lag() + 2);
  const std::vector<AlignedSegment>& fit = split.fit;
  if (fit.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat("history: nothing left to fit after holding out the newest ",
                     definition.validation.holdout_fraction * 100.0, " % of the rows"));
  }
  if (!Report(progress, BuildPhase::kRules, 0.0, "building R1")) return Cancelled();
  FMPC_RETURN_IF_ERROR(BuildRaw(spec, fit, &out));
  if (!Report(progress, BuildPhase::kRules, 0.5,
              absl::StrCat(out.statistics.raw_rule_count, " raw rules"))) {
    return Cancelled();
  }
  const IncrementalLayout layout{spec.ny(), spec.nu(), spec.output_order, spec.input_order};
  absl::StatusOr<IncrementalRules> r2 = ExtractIncrementalRules(ScaleSegments(spec, fit), layout);
  if (!r2.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat("history: cannot build R2: ", r2.status().message()));
  }
  out.statistics.incremental_rule_count = r2->size();
  if (!Report(progress, BuildPhase::kRules, 1.0,
              absl::StrCat(out.statistics.incremental_rule_count, " incremental rules"))) {
    return Cancelled();
  }
  if (!Report(progress, BuildPhase::kFractal, 0.0, "tau")) return Cancelled();
  ModelDefinition reducing = definition;
  const std::string noise_note = NoiseFloor(fit, &reducing);
  FMPC_RETURN_IF_ERROR(BuildFractal(reducing, *r2, &out));
  if (!Report(progress, BuildPhase::kFractal, 1.0,
              absl::StrCat(out.statistics.fractal_rule_count, " representatives"))) {
    return Cancelled();
  }
  FMPC_RETURN_IF_ERROR(BuildLinearModels(definition, fit, &out));
  if (!Report(progress, BuildPhase::kValidating, 0.0,
              absl::StrCat("scoring on ", Rows(split.held_out), " held-out rows"))) {
    return Cancelled();
  }
  FMPC_RETURN_IF_ERROR(ScoreHoldout(definition, split, incumbent, &out));
  if (!noise_note.empty()) {
    absl::StrAppend(&out.validation.note, out.validation.note.empty() ? "" : "; ", noise_note);
  }
  if (!Report(progress, BuildPhase::kValidating, 1.0, "scored")) return Cancelled();
  return out;
}

namespace {

absl::StatusOr<std::shared_ptr<const RawRulePredictor>> DecodeRaw(std::string_view r_blob,
                                                                  int max_horizon) {
  FMPC_ASSIGN_OR_RETURN(RawRuleSet raw, RawRuleSet::DecodeBlob(r_blob));
  RawRulePredictor::Options options;
  options.max_steps = max_horizon;
  return std::make_shared<const RawRulePredictor>(std::move(raw), options);
}

}  // namespace

PredictorKind ServedKind(const ModelDefinition& definition, const ModelEncodings& encodings) {
  if (definition.predictor != PredictorKind::kAuto) return definition.predictor;
  if (encodings.served != PredictorKind::kAuto) return encodings.served;
  return encodings.lmn_blob.empty() ? PredictorKind::kLocalLinear
                                    : PredictorKind::kLocalModelNetwork;
}

absl::StatusOr<std::shared_ptr<const Predictor>> MakePredictor(const ModelDefinition& definition,
                                                               const ModelEncodings& encodings) {
  const PredictorKind kind = ServedKind(definition, encodings);
  if (kind != definition.predictor) {
    ModelDefinition served = definition;
    served.predictor = kind;
    return MakePredictor(served, encodings);
  }
  if (definition.predictor == PredictorKind::kArx) {
    if (encodings.arx_blob.empty()) {
      return absl::FailedPreconditionError(
          "arx: this rule-set version was stored without an ARX baseline (rebuild the model)");
    }
    FMPC_ASSIGN_OR_RETURN(LinearPredictor arx, DecodeArx(encodings.arx_blob, definition.spec));
    auto linear = std::make_shared<const LinearPredictor>(std::move(arx));
    // Versions stored before the network was built with every version have no data density:
    // their ARX keeps a coverage of 1.
    if (encodings.lmn_blob.empty()) return std::shared_ptr<const Predictor>(std::move(linear));
    FMPC_ASSIGN_OR_RETURN(
        LocalModelNetwork support,
        LocalModelNetwork::Decode(encodings.lmn_blob, definition.spec, definition.max_horizon));
    return std::shared_ptr<const Predictor>(std::make_shared<const SupportedPredictor>(
        std::move(linear), std::make_shared<const LocalModelNetwork>(std::move(support))));
  }
  if (definition.predictor == PredictorKind::kLocalModelNetwork) {
    if (encodings.lmn_blob.empty()) {
      return absl::FailedPreconditionError(
          "lmn: this rule-set version was stored without a local model network (rebuild the "
          "model)");
    }
    FMPC_ASSIGN_OR_RETURN(
        LocalModelNetwork lmn,
        LocalModelNetwork::Decode(encodings.lmn_blob, definition.spec, definition.max_horizon));
    return std::shared_ptr<const Predictor>(
        std::make_shared<const LocalModelNetwork>(std::move(lmn)));
  }
  if (definition.predictor == PredictorKind::kRaw) {
    FMPC_ASSIGN_OR_RETURN(std::shared_ptr<const RawRulePredictor> raw,
                          DecodeRaw(encodings.r_blob, definition.max_horizon));
    return std::shared_ptr<const Predictor>(std::move(raw));
  }
  FMPC_ASSIGN_OR_RETURN(FractalRuleSet set, DecodeFractalRuleSet(encodings.s_blob));
  ChiOptions chi = definition.chi;
  chi.max_horizon = definition.max_horizon;
  chi.variant = definition.predictor == PredictorKind::kAverage ? ChiVariant::kAverage
                : definition.predictor == PredictorKind::kScheduledLinear
                    ? ChiVariant::kScheduledLinear
                    : ChiVariant::kLocalLinear;
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<FractalRulePredictor> fractal,
                        FractalRulePredictor::Create(std::move(set), definition.spec.output_ranges,
                                                     definition.spec.input_ranges, chi));
  if (definition.predictor != PredictorKind::kHybrid) {
    return std::shared_ptr<const Predictor>(std::move(fractal));
  }
  FMPC_ASSIGN_OR_RETURN(std::shared_ptr<const RawRulePredictor> raw,
                        DecodeRaw(encodings.r_blob, definition.max_horizon));
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<HybridRulePredictor> hybrid,
                        HybridRulePredictor::Create(
                            std::move(raw), std::shared_ptr<const Predictor>(std::move(fractal))));
  return std::shared_ptr<const Predictor>(std::move(hybrid));
}

int64_t WindowReadSpanUs(const ModelDefinition& definition) {
  return (definition.lag() + 3) * definition.spec.ts_us + definition.max_hold_us;
}

absl::StatusOr<History> WindowAt(const ModelDefinition& definition,
                                 std::span<const TagSamples> samples, int64_t* end_us) {
  const ModelSpec& spec = definition.spec;
  const int ny = spec.ny();
  const int nu = spec.nu();
  const int n = spec.output_order;
  const int m = spec.input_order;
  FMPC_RETURN_IF_ERROR(CheckSampleCount(definition, samples));
  for (int t = 0; t < ny + nu; ++t) {
    if (samples[static_cast<std::size_t>(t)].timestamp_us.empty()) {
      const std::string& tag = t < ny ? spec.output_tags[static_cast<std::size_t>(t)]
                                      : spec.input_tags[static_cast<std::size_t>(t - ny)];
      return absl::FailedPreconditionError(
          absl::StrCat("window: no recent GOOD/UNCERTAIN samples of tag '", tag, "'"));
    }
  }
  const int64_t rows_needed = definition.lag() + 1;
  FMPC_ASSIGN_OR_RETURN(std::vector<AlignedSegment> segments,
                        Align(definition, samples, rows_needed, nullptr));
  if (segments.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat("window: the historian holds fewer than ", rows_needed,
                     " consecutive sample periods where every output and input tag has a value"));
  }
  // Sample k is the grid instant of the newest output sample: the grid's last-value hold may
  // run past it, and those held rows are not measurements.
  int64_t newest = 0;
  for (int t = 0; t < ny; ++t) {
    newest = std::max(newest, samples[static_cast<std::size_t>(t)].timestamp_us.back());
  }
  const AlignedSegment* found = nullptr;
  int64_t k = -1;
  for (auto it = segments.rbegin(); it != segments.rend(); ++it) {
    if (it->start_us > newest) continue;
    found = &*it;
    k = std::min<int64_t>(it->rows() - 1, (newest - it->start_us) / it->ts_us);
    break;
  }
  if (found == nullptr || k < definition.lag()) {
    return absl::FailedPreconditionError(absl::StrCat(
        "window: fewer than ", rows_needed,
        " consecutive sample periods up to the newest output sample where every output and "
        "input tag has a value"));
  }
  History h;
  h.y = found->values.block(k - n, 0, n + 1, ny).transpose();
  // u_{k−m} … u_{k−1}: row k−1 holds the input applied during [k−1, k), as in the rules.
  h.u = found->values.block(k - m, ny, m, nu).transpose();
  if (end_us != nullptr) *end_us = found->time_us(k);
  return h;
}

}  // namespace fmpc
