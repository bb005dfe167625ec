#include "server/rule_set_builder.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "server/model_cache.h"
#include "server/models_conversion.h"
#include "storage/rebuild_locks.h"

namespace fmpc {
namespace {

// All GOOD/UNCERTAIN samples of `tag` in [from_us, to_us), oldest first, read in pages of the
// store's largest query.
absl::Status ReadTag(SampleStore& store, const std::string& tag, int64_t from_us, int64_t to_us,
                     TagSamples* out) {
  SampleQuery query;
  query.tags = {tag};
  query.from_us = from_us;
  query.to_us = to_us;
  query.limit = kMaxQueryLimit;
  query.exclude_bad = true;
  for (;;) {
    absl::StatusOr<std::vector<TagSeries>> series = store.Query(query);
    if (absl::IsNotFound(series.status())) {
      return absl::FailedPreconditionError(
          absl::StrCat("history: tag '", tag, "' has no samples in the historian"));
    }
    FMPC_RETURN_IF_ERROR(series.status());
    const TagSeries& s = series->front();
    AppendPoints(s, out);
    if (!s.truncated || s.points.empty()) return absl::OkStatus();
    query.from_us = s.points.back().timestamp_us + 1;
  }
}

fmpc::v1::RebuildPhase ToProtoPhase(BuildPhase phase) {
  switch (phase) {
    case BuildPhase::kResampling:
      return fmpc::v1::REBUILD_PHASE_RESAMPLING;
    case BuildPhase::kRules:
      return fmpc::v1::REBUILD_PHASE_RULES;
    case BuildPhase::kFractal:
      return fmpc::v1::REBUILD_PHASE_FRACTAL;
    case BuildPhase::kValidating:
      return fmpc::v1::REBUILD_PHASE_VALIDATING;
  }
  return fmpc::v1::REBUILD_PHASE_VALIDATING;
}

}  // namespace

void AppendPoints(const TagSeries& series, TagSamples* out) {
  for (const StoredPoint& p : series.points) {
    out->timestamp_us.push_back(p.timestamp_us);
    out->value.push_back(p.value);
    out->quality.push_back(p.quality);
  }
}

namespace {

// Every GOOD/UNCERTAIN sample of the model's outputs and inputs in the request's range, in
// pipeline order; `newest` gets the newest timestamp read.
absl::StatusOr<std::vector<TagSamples>> ReadHistory(const ServiceContext& context,
                                                    const ModelDefinition& definition,
                                                    const fmpc::v1::RebuildRuleSetRequest& request,
                                                    RebuildProgressSink& sink, int64_t* newest) {
  std::vector<std::string> tags = definition.spec.output_tags;
  tags.insert(tags.end(), definition.spec.input_tags.begin(), definition.spec.input_tags.end());
  std::vector<TagSamples> samples(tags.size());
  *newest = 0;
  for (std::size_t i = 0; i < tags.size(); ++i) {
    if (sink.Cancelled()) return absl::CancelledError("rebuild: cancelled by the client");
    sink.Report(fmpc::v1::REBUILD_PHASE_LOADING,
                static_cast<double>(i) / static_cast<double>(tags.size()),
                absl::StrCat("reading ", tags[i]));
    FMPC_RETURN_IF_ERROR(
        ReadTag(*context.samples, tags[i], request.from_us(), request.to_us(), &samples[i]));
    if (!samples[i].timestamp_us.empty()) {
      *newest = std::max(*newest, samples[i].timestamp_us.back());
    }
  }
  sink.Report(fmpc::v1::REBUILD_PHASE_LOADING, 1.0, "samples read");
  return samples;
}

RuleSetStats ToRuleSetStats(const ModelStatistics& st) {
  RuleSetStats out;
  out.raw_rule_count = st.raw_rule_count;
  out.incremental_rule_count = st.incremental_rule_count;
  out.fractal_rule_count = st.fractal_rule_count;
  out.quiescent_rule_count = st.quiescent_rule_count;
  out.fractal_dimension = st.fractal_dimension;
  out.r_memory_bytes = st.r_memory_bytes;
  out.s_memory_bytes = st.s_memory_bytes;
  out.samples_used = st.samples_used;
  out.segments = st.segments;
  return out;
}

// Whether the new version becomes active, and the note that says why not (or that it was
// forced past the gate).
struct ActivationDecision {
  bool activate = false;
  std::string note;
};

ActivationDecision Decide(const fmpc::v1::RebuildRuleSetRequest& request,
                          const GateVerdict& verdict) {
  ActivationDecision d;
  d.activate = !request.skip_activation() && (verdict.pass || request.force_activation());
  if (!request.skip_activation() && !verdict.pass) {
    d.note = request.force_activation()
                 ? absl::StrCat("activated by force_activation although ", verdict.reason)
                 : absl::StrCat("not activated: ", verdict.reason);
  }
  return d;
}

// The cached snapshot of the model, reloaded first when it is not the version the record says
// is active (another replica activated one since this replica last looked).
absl::StatusOr<std::shared_ptr<const LoadedModel>> ActiveSnapshot(const ServiceContext& context,
                                                                  const ModelRecord& record) {
  std::shared_ptr<const LoadedModel> active = context.models->Get(record.name);
  if (active == nullptr || active->rule_set_version != record.active_version) {
    FMPC_RETURN_IF_ERROR(context.models->Reload(*context.repository, record.name));
    active = context.models->Get(record.name);
  }
  return active;
}

// The model's updated_us after this build's activation, so that the cache's next refresh takes
// the snapshot for current; 0 (reloaded once more) when it cannot be read.
int64_t UpdatedUs(const ServiceContext& context, const std::string& model) {
  absl::StatusOr<ModelRecord> record = context.repository->GetModel(model);
  return record.ok() ? record->updated_us : 0;
}

// The predictor a version serves and, unless that is the ARX, the version's ARX beside it (an
// ARX that is missing or does not decode leaves no baseline).
absl::StatusOr<StoredPredictors> PredictorsOf(const ModelDefinition& definition,
                                              const ModelEncodings& encodings) {
  StoredPredictors out;
  FMPC_ASSIGN_OR_RETURN(out.served, MakePredictor(definition, encodings));
  if (ServedKind(definition, encodings) != PredictorKind::kArx && !encodings.arx_blob.empty()) {
    ModelDefinition arx = definition;
    arx.predictor = PredictorKind::kArx;
    absl::StatusOr<std::shared_ptr<const Predictor>> baseline = MakePredictor(arx, encodings);
    if (baseline.ok()) out.baseline = *std::move(baseline);
  }
  return out;
}

}  // namespace

absl::StatusOr<fmpc::v1::BuildStatistics> BuildRuleSet(
    const ServiceContext& context, const fmpc::v1::RebuildRuleSetRequest& request,
    RebuildProgressSink& sink) {
  const auto start = std::chrono::steady_clock::now();
  auto seconds = [&start] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  // Held until the new version is stored and activated, or the build ends otherwise: a second
  // rebuild of the model, on this replica or another, is refused at once instead of racing this
  // one to a version that would silently replace the other's.
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<RebuildLease> lease,
                        context.rebuild_locks->TryLockRebuild(request.model()));
  FMPC_ASSIGN_OR_RETURN(ModelRecord record, context.repository->GetModel(request.model()));
  FMPC_ASSIGN_OR_RETURN(fmpc::v1::ModelSpec spec, ParseStoredSpec(record));
  const int mode = request.mode_override() != fmpc::v1::SIMILARITY_MODE_UNSPECIFIED
                       ? request.mode_override()
                       : spec.fractal().mode();
  FMPC_ASSIGN_OR_RETURN(ModelDefinition definition, ToModelDefinition(spec, context.max_horizon));
  definition.reduction.mode = SimilarityModeFromProto(mode);
  int64_t newest = 0;
  FMPC_ASSIGN_OR_RETURN(std::vector<TagSamples> samples,
                        ReadHistory(context, definition, request, sink, &newest));

  // The version active now is scored on the same held-out data: the gate's second reference.
  FMPC_ASSIGN_OR_RETURN(const std::shared_ptr<const LoadedModel> active,
                        ActiveSnapshot(context, record));
  const bool has_active =
      active != nullptr && active->rule_set_version > 0 && active->predictor != nullptr;
  FMPC_ASSIGN_OR_RETURN(BuiltModel built,
                        BuildModel(
                            definition, samples,
                            [&sink](BuildPhase phase, double fraction, const std::string& message) {
                              sink.Report(ToProtoPhase(phase), fraction, message);
                              return !sink.Cancelled();
                            },
                            has_active ? active->predictor.get() : nullptr));
  const GateVerdict verdict = JudgeActivation(built.validation, spec.validation().gate_margin());
  fmpc::v1::ValidationReport validation;
  ToProto(built.validation, verdict, definition, &validation);
  validation.set_served_predictor(ToProtoVariant(ServedKind(definition, built.encodings)));
  if (has_active) validation.set_active_version(active->rule_set_version);
  if (sink.Cancelled()) return absl::CancelledError("rebuild: cancelled by the client");

  sink.Report(fmpc::v1::REBUILD_PHASE_STORING, 0.0, "writing the new version");
  NewRuleSet set;
  set.mode = mode;
  set.from_us = request.from_us();
  set.to_us = request.to_us() != 0 ? request.to_us() : newest + 1;
  set.stats = ToRuleSetStats(built.statistics);
  set.stats.build_seconds = seconds();
  set.validation = validation.SerializeAsString();
  const ActivationDecision decision = Decide(request, verdict);
  // Decode before storing: a set the server cannot load must not become active.
  FMPC_ASSIGN_OR_RETURN(StoredPredictors predictors, PredictorsOf(definition, built.encodings));
  set.r_blob = std::move(built.encodings.r_blob);
  set.s_blob = std::move(built.encodings.s_blob);
  set.arx_blob = std::move(built.encodings.arx_blob);
  set.lmn_blob = std::move(built.encodings.lmn_blob);
  FMPC_RETURN_IF_ERROR(lease->StillHeld());
  FMPC_ASSIGN_OR_RETURN(RuleSetInfo info,
                        context.repository->AddRuleSet(request.model(), set, decision.activate));
  if (decision.activate) {
    auto model = std::make_shared<LoadedModel>();
    model->spec = spec;
    model->definition = definition;
    model->rule_set_version = info.version;
    model->updated_us = UpdatedUs(context, request.model());
    model->predictor = std::move(predictors.served);
    model->baseline = std::move(predictors.baseline);
    context.models->Put(request.model(), std::move(model));
  }
  sink.Report(fmpc::v1::REBUILD_PHASE_STORING, 1.0, absl::StrCat("version ", info.version));
  fmpc::v1::BuildStatistics stats;
  ToProto(info, &stats);
  stats.set_activated(decision.activate);
  stats.set_activation_note(decision.note);
  stats.set_build_seconds(seconds());
  return stats;
}

absl::StatusOr<fmpc::v1::OrdersChoice> ChooseSpecOrders(const ServiceContext& context,
                                                        fmpc::v1::ModelSpec* spec) {
  FMPC_ASSIGN_OR_RETURN(ModelDefinition definition, ToModelDefinition(*spec, context.max_horizon));
  std::vector<std::string> tags = definition.spec.output_tags;
  tags.insert(tags.end(), definition.spec.input_tags.begin(), definition.spec.input_tags.end());
  std::vector<TagSamples> samples(tags.size());
  int64_t read = 0;
  for (std::size_t i = 0; i < tags.size(); ++i) {
    SampleQuery query;
    query.tags = {tags[i]};
    query.limit = kOrdersSamplesPerTag;
    query.order = SampleOrder::kDescending;
    query.exclude_bad = true;
    absl::StatusOr<std::vector<TagSeries>> series = context.samples->Query(query);
    if (absl::IsNotFound(series.status()) || (series.ok() && series->front().points.empty())) {
      return absl::FailedPreconditionError(absl::StrCat(
          "spec.output_order: 0 chooses the orders from the history, but tag '", tags[i],
          "' has no samples in the historian; ingest the plant's history first or give "
          "output_order and input_order"));
    }
    FMPC_RETURN_IF_ERROR(series.status());
    TagSeries& s = series->front();
    std::reverse(s.points.begin(), s.points.end());
    AppendPoints(s, &samples[i]);
    read += static_cast<int64_t>(s.points.size());
  }
  absl::StatusOr<OrdersChoice> choice = ChooseOrdersFromHistory(definition, samples);
  if (!choice.ok()) {
    return absl::Status(choice.status().code(),
                        absl::StrCat("spec.output_order: 0 chooses the orders from the history: ",
                                     choice.status().message()));
  }
  spec->set_output_order(choice->output_order);
  spec->set_input_order(choice->input_order);
  fmpc::v1::OrdersChoice out;
  for (std::size_t j = 0; j < choice->input_delay.size(); ++j) {
    auto* d = out.add_dead_times();
    d->set_tag(definition.spec.input_tags[j]);
    d->set_samples(choice->input_delay[j]);
  }
  for (const OrdersCandidate& c : choice->candidates) {
    auto* o = out.add_candidates();
    o->set_output_order(c.output_order);
    o->set_input_order(c.input_order);
    o->set_horizon_pct(c.horizon_pct);
    o->set_free_run_pct(c.free_run_pct);
  }
  out.set_horizon(OrdersOptions{}.horizon);
  out.set_fit_rows(choice->fit_rows);
  out.set_holdout_rows(choice->holdout_rows);
  out.set_samples_read(read);
  return out;
}

absl::StatusOr<StoredPredictors> MakeStoredPredictors(const ModelDefinition& definition,
                                                      const RuleSet& rule_set) {
  ModelEncodings encodings{rule_set.r_blob, rule_set.s_blob, rule_set.arx_blob, rule_set.lmn_blob};
  // An AUTO model is served by the kind its rebuild chose, kept in the version's validation.
  fmpc::v1::ValidationReport validation;
  if (definition.predictor == PredictorKind::kAuto && !rule_set.info.validation.empty() &&
      validation.ParseFromString(rule_set.info.validation) &&
      validation.served_predictor() != fmpc::v1::PREDICTOR_VARIANT_AUTO &&
      validation.served_predictor() != fmpc::v1::PREDICTOR_VARIANT_UNSPECIFIED) {
    encodings.served = PredictorKindFromProto(validation.served_predictor());
  }
  return PredictorsOf(definition, encodings);
}

}  // namespace fmpc
