#include "server/control_service.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <optional>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/time/clock.h"
#include "core/base/status_macros.h"
#include "core/model/model_pipeline.h"
#include "core/model/output_range.h"
#include "server/call_auth.h"
#include "server/control_conversion.h"
#include "server/metrics.h"
#include "server/models_conversion.h"
#include "server/quoted.h"
#include "server/rule_set_builder.h"
#include "server/status_mapping.h"

namespace fmpc {
namespace {

absl::Status CheckCommon(const std::string& model, int64_t version) {
  FMPC_RETURN_IF_ERROR(CheckModelName(model, "model"));
  if (version < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("rule_set_version: must be >= 0 (0 = active), got ", version));
  }
  return absl::OkStatus();
}

// The model's cached snapshot. A miss, or a model cached without an active rule set, reads the
// repository once before answering NOT_FOUND or "no active rule set": a model created, or its
// first rule set activated, a moment ago through another replica is served before this
// replica's next refresh. Storage queue only (may read the store).
absl::StatusOr<std::shared_ptr<const LoadedModel>> CachedModel(const ServiceContext& ctx,
                                                               const std::string& model) {
  std::shared_ptr<const LoadedModel> cached = ctx.models->Get(model);
  if (cached == nullptr || cached->rule_set_version == 0) {
    FMPC_RETURN_IF_ERROR(ctx.models->Reload(*ctx.repository, model));
    cached = ctx.models->Get(model);
  }
  if (cached == nullptr) {
    return absl::NotFoundError(absl::StrCat("model: no model named ", Quoted(model)));
  }
  return cached;
}

// The snapshot that answers: the cached active one, or an explicit version from the store.
// Storage queue only (may read the store).
absl::StatusOr<std::shared_ptr<const LoadedModel>> Snapshot(const ServiceContext& ctx,
                                                            const std::string& model,
                                                            int64_t version) {
  FMPC_ASSIGN_OR_RETURN(std::shared_ptr<const LoadedModel> snapshot, CachedModel(ctx, model));
  if (version != 0) {
    absl::StatusOr<std::shared_ptr<const LoadedModel>> loaded =
        ctx.models->LoadVersion(*ctx.repository, model, version);
    // The model exists, so NOT_FOUND is the version: said with the request's field name.
    if (absl::IsNotFound(loaded.status())) {
      return absl::NotFoundError(absl::StrCat("rule_set_version: model ", Quoted(model),
                                              " has no rule set version ", version));
    }
    FMPC_ASSIGN_OR_RETURN(snapshot, std::move(loaded));
  }
  if (snapshot->rule_set_version == 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("model ", Quoted(model),
                     ": no active rule set (run RebuildRuleSet; a version the validation gate "
                     "refused is listed by ListRuleSets and can be activated by hand)"));
  }
  if (snapshot->predictor == nullptr) {
    return absl::FailedPreconditionError(
        absl::StrCat("model ", Quoted(model), ": rule set version ", snapshot->rule_set_version,
                     " cannot be used: ", snapshot->load_error));
  }
  return snapshot;
}

// The window at sample k from the historian's newest samples of the model's outputs and inputs.
absl::StatusOr<History> WindowFromHistorian(const ServiceContext& ctx, const LoadedModel& model,
                                            int64_t* end_us) {
  const ModelSpec& rules = model.definition.spec;
  std::vector<std::string> tags = rules.output_tags;
  tags.insert(tags.end(), rules.input_tags.begin(), rules.input_tags.end());
  // Newest GOOD/UNCERTAIN output sample decides k; read a span behind it for every tag.
  int64_t newest = -1;
  for (const std::string& tag : rules.output_tags) {
    SampleQuery latest;
    latest.tags = {tag};
    latest.limit = 1;
    latest.order = SampleOrder::kDescending;
    latest.exclude_bad = true;
    absl::StatusOr<std::vector<TagSeries>> s = ctx.samples->Query(latest);
    if (absl::IsNotFound(s.status()) || (s.ok() && s->front().points.empty())) {
      return absl::FailedPreconditionError(absl::StrCat(
          "window: the historian has no GOOD/UNCERTAIN samples of output '", tag, "'"));
    }
    FMPC_RETURN_IF_ERROR(s.status());
    newest = std::max(newest, s->front().points.front().timestamp_us);
  }
  SampleQuery query;
  query.tags = tags;
  query.from_us = std::max<int64_t>(0, newest - WindowReadSpanUs(model.definition));
  query.to_us = newest + 1;
  query.limit = kMaxQueryLimit;
  query.exclude_bad = true;
  absl::StatusOr<std::vector<TagSeries>> series = ctx.samples->Query(query);
  if (absl::IsNotFound(series.status())) {
    return absl::FailedPreconditionError(absl::StrCat("window: ", series.status().message()));
  }
  FMPC_RETURN_IF_ERROR(series.status());
  std::vector<TagSamples> samples(series->size());
  for (std::size_t i = 0; i < series->size(); ++i) AppendPoints((*series)[i], &samples[i]);
  return WindowAt(model.definition, samples, end_us);
}

std::chrono::steady_clock::time_point SteadyDeadline(const grpc::CallbackServerContext& call) {
  const auto system_deadline = call.deadline();
  if (system_deadline == std::chrono::system_clock::time_point::max()) {
    return std::chrono::steady_clock::time_point::max();
  }
  const auto left = system_deadline - std::chrono::system_clock::now();
  return std::chrono::steady_clock::now() +
         std::chrono::duration_cast<std::chrono::steady_clock::duration>(left);
}

// What the range guard did to the solver's answer.
enum class Guarded { kNothing, kPlanStands, kArxRung, kHeld };

struct GuardVerdict {
  Guarded action = Guarded::kNothing;
  std::string note;  // why (empty for kNothing)
};

// The ARX rung: the same move problem on the version's ARX, taken when one of its solves (full
// or relaxed) produced it and its predicted trajectory stays inside the band. Null otherwise.
std::optional<NmpcResult> SolveOnBaseline(ControlEngine& engine, const std::string& model,
                                          const std::shared_ptr<const LoadedModel>& snapshot,
                                          const NmpcOptions& options, const std::string& key,
                                          const NmpcRequest& request) {
  if (snapshot->baseline == nullptr) return std::nullopt;
  absl::StatusOr<Nmpc*> arx = engine.ControllerFor(model, snapshot, options, key, true);
  if (!arx.ok()) return std::nullopt;
  absl::StatusOr<NmpcResult> r = (*arx)->OptimizeMove(request);
  if (!r.ok() || (r->rung != Rung::kFullSolve && r->rung != Rung::kRelaxedSolve) ||
      CheckOutputRange(r->prediction, snapshot->definition.spec).steps > 0) {
    return std::nullopt;
  }
  return *std::move(r);
}

// The range guard: a plan whose predicted outputs leave the band the model was built for is not
// applied. The ARX rung is tried first; without it u_{k−1} is held, re-predicted so that the
// response shows what holding does. When holding leaves the band too (the plant is already
// outside it, or the dead time carries it out) and the plan strays less than holding, the plan
// stands: it is the one that brings the output back, and holding would keep driving it out.
GuardVerdict GuardPlan(ControlEngine& engine, const std::string& model,
                       const std::shared_ptr<const LoadedModel>& snapshot,
                       const NmpcOptions& options, const std::string& key,
                       const NmpcRequest& request, NmpcResult* r) {
  const ModelSpec& spec = snapshot->definition.spec;
  const History& history = request.history;
  const RangeViolation violation = CheckOutputRange(r->prediction, spec);
  if (violation.steps == 0 || history.u.cols() == 0) return {};
  if (std::optional<NmpcResult> arx =
          SolveOnBaseline(engine, model, snapshot, options, key, request)) {
    *r = *std::move(arx);
    return {Guarded::kArxRung,
            absl::StrCat("ARX rung: the model's plan predicts ", violation.Describe(spec),
                         "; the ARX's plan stays inside")};
  }
  const Eigen::VectorXd last = history.u.col(history.u.cols() - 1);
  const Eigen::MatrixXd hold_plan = last.replicate(1, std::max<Eigen::Index>(r->plan.cols(), 1));
  Eigen::MatrixXd prediction;
  PredictionQuality quality;
  const bool predicted =
      snapshot->predictor->Predict(history, hold_plan, &prediction, nullptr, &quality).ok();
  if (predicted) {
    const RangeViolation holding = CheckOutputRange(prediction, spec);
    if (holding.steps > 0 && violation.excursion < holding.excursion) {
      return {Guarded::kPlanStands,
              absl::StrCat("range guard: holding the last input predicts ", holding.Describe(spec),
                           " too; the plan strays less (",
                           absl::StrFormat("%.3g", violation.excursion), " against ",
                           absl::StrFormat("%.3g", holding.excursion), " span-steps) and stands")};
    }
  }
  r->move = last;
  r->plan = hold_plan;
  r->screened = false;
  if (predicted) {
    r->prediction = std::move(prediction);
    r->quality = std::move(quality);
  }
  return {Guarded::kHeld,
          absl::StrCat("hold last input: the solver's plan predicts ", violation.Describe(spec))};
}

absl::Status RunPredict(const ServiceContext& ctx, const fmpc::v1::PredictRequest& request,
                        fmpc::v1::PredictResponse* response) {
  FMPC_ASSIGN_OR_RETURN(std::shared_ptr<const LoadedModel> snapshot,
                        Snapshot(ctx, request.model(), request.rule_set_version()));
  const fmpc::v1::ModelSpec& spec = snapshot->spec;
  FMPC_ASSIGN_OR_RETURN(Eigen::MatrixXd plan,
                        PlanFromProto(spec, request.planned_inputs(), request.horizon()));
  int64_t end_us = 0;
  History history;
  if (request.has_window()) {
    FMPC_ASSIGN_OR_RETURN(history, HistoryFromProto(spec, request.window()));
    end_us = request.window().end_timestamp_us();
  } else {
    FMPC_ASSIGN_OR_RETURN(history, WindowFromHistorian(ctx, *snapshot, &end_us));
  }
  Eigen::MatrixXd prediction;
  PredictionQuality quality;
  FMPC_RETURN_IF_ERROR(snapshot->predictor->Predict(history, plan, &prediction, nullptr, &quality));
  OutputsToProto(spec, prediction, response->mutable_predicted_outputs());
  for (int j = 0; j < quality.coverage.size(); ++j) response->add_coverage(quality.coverage[j]);
  const int out_of_range = CheckOutputRange(prediction, snapshot->definition.spec).steps;
  response->set_extrapolated(quality.extrapolated_steps > 0 || out_of_range > 0);
  response->set_extrapolated_steps(quality.extrapolated_steps);
  response->set_out_of_range_steps(out_of_range);
  response->set_rule_set_version(snapshot->rule_set_version);
  response->set_window_end_timestamp_us(end_us);
  return absl::OkStatus();
}

// The audit record of an answered OptimizeMove, appended without waiting for its commit (the
// answer must not wait for an fsync); a record the store cannot take is logged, not retried.
void RecordMove(const ServiceContext& ctx, const fmpc::v1::OptimizeMoveRequest& request,
                const std::string& caller, const fmpc::v1::OptimizeMoveResponse& response) {
  if (ctx.metrics != nullptr) {
    ctx.metrics->RecordSolve(fmpc::v1::SolverStatus_Name(response.summary().status()),
                             fmpc::v1::FallbackRung_Name(response.summary().rung()),
                             response.summary().iterations());
  }
  if (ctx.audit == nullptr) return;
  fmpc::v1::MoveRecord record;
  record.set_time_us(absl::ToUnixMicros(absl::Now()));
  record.set_model(request.model());
  record.set_caller(caller);
  *record.mutable_set_points() = request.set_points();
  for (const fmpc::v1::TagValues& trajectory : request.set_point_trajectory()) {
    if (trajectory.values_size() == 0) continue;
    fmpc::v1::TagValue* first = record.add_set_points();
    first->set_tag(trajectory.tag());
    first->set_value(trajectory.values(0));
  }
  *record.mutable_response() = response;
  ctx.audit->AppendMoveAsync(request.model(), record.time_us(), record.SerializeAsString(),
                             ctx.audit_moves_per_model,
                             [model = request.model()](const absl::Status& s) {
                               if (!s.ok()) {
                                 spdlog::warn("event=move_not_audited model={} message=\"{}\"",
                                              model, std::string(s.message()));
                               }
                             });
}

}  // namespace

ControlEngine::ControlEngine(int queue_capacity) {
  SolverThread::Options options;
  options.queue_capacity = queue_capacity;
  solver_ = std::make_unique<SolverThread>(options);
}

ControlEngine::~ControlEngine() { Shutdown(); }

void ControlEngine::Shutdown() {
  if (solver_ != nullptr) solver_->Shutdown();
}

absl::StatusOr<Nmpc*> ControlEngine::ControllerFor(const std::string& model,
                                                   std::shared_ptr<const LoadedModel> snapshot,
                                                   const NmpcOptions& options,
                                                   const std::string& options_key, bool baseline) {
  const Predictor* predictor = baseline ? snapshot->baseline.get() : snapshot->predictor.get();
  if (predictor == nullptr) return absl::FailedPreconditionError("the model has no such predictor");
  std::map<std::string, Entry>& of_model = controllers_[model];
  // A serialized message never starts with 0xff (it would be wire type 7, which does not exist),
  // so the baseline's key cannot be another caller's overrides.
  const std::string key = baseline ? '\xff' + options_key : options_key;
  auto it = of_model.find(key);
  if (it == of_model.end() && static_cast<int>(of_model.size()) >= kControllersPerModel) {
    auto oldest = of_model.begin();
    for (auto e = of_model.begin(); e != of_model.end(); ++e) {
      if (e->second.last_used < oldest->second.last_used) oldest = e;
    }
    of_model.erase(oldest);
  }
  Entry& e = of_model[key];
  if (e.nmpc == nullptr || e.snapshot != snapshot) {
    FMPC_ASSIGN_OR_RETURN(std::unique_ptr<Nmpc> nmpc, Nmpc::Create(predictor, options));
    e.nmpc = std::move(nmpc);
    e.snapshot = std::move(snapshot);
  }
  e.last_used = ++uses_;
  return e.nmpc.get();
}

bool ControlEngine::Reset(const std::string& model) { return controllers_.erase(model) > 0; }

grpc::ServerUnaryReactor* ControlService::Predict(grpc::CallbackServerContext* call,
                                                  const fmpc::v1::PredictRequest* request,
                                                  fmpc::v1::PredictResponse* response) {
  grpc::ServerUnaryReactor* reactor = call->DefaultReactor();
  absl::StatusOr<Principal> principal =
      AuthorizeCall(*context_, *call, Access::kOperator, "Control.Predict");
  absl::Status status = principal.status();
  if (status.ok()) status = CheckCommon(request->model(), request->rule_set_version());
  if (status.ok() && (request->horizon() < 1 || request->horizon() > context_->max_horizon)) {
    status = absl::InvalidArgumentError(absl::StrCat(
        "horizon: must be in [1, ", context_->max_horizon, "], got ", request->horizon()));
  }
  if (status.ok()) {
    const ServiceContext* ctx = context_;
    status = ctx->storage_queue->TrySubmit([ctx, request, response, reactor] {
      reactor->Finish(ToGrpcStatus(RunPredict(*ctx, *request, response)));
    });
  }
  if (!status.ok()) reactor->Finish(ToGrpcStatus(status));
  return reactor;
}

grpc::ServerUnaryReactor* ControlService::OptimizeMove(grpc::CallbackServerContext* call,
                                                       const fmpc::v1::OptimizeMoveRequest* request,
                                                       fmpc::v1::OptimizeMoveResponse* response) {
  grpc::ServerUnaryReactor* reactor = call->DefaultReactor();
  absl::StatusOr<Principal> principal =
      AuthorizeCall(*context_, *call, Access::kOperator, "Control.OptimizeMove");
  absl::Status status = principal.status();
  if (status.ok()) status = CheckCommon(request->model(), request->rule_set_version());
  if (status.ok()) {
    const ServiceContext* ctx = context_;
    const auto deadline = SteadyDeadline(*call);
    std::string caller = principal->name;
    status = ctx->storage_queue->TrySubmit([ctx, request, response, reactor, deadline,
                                            caller = std::move(caller)] {
      absl::Status s = [&]() -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(std::shared_ptr<const LoadedModel> snapshot,
                              Snapshot(*ctx, request->model(), request->rule_set_version()));
        const fmpc::v1::ModelSpec& spec = snapshot->spec;
        FMPC_ASSIGN_OR_RETURN(NmpcOptions options,
                              NmpcOptionsFromProto(spec, request->overrides(), ctx->max_horizon));
        NmpcRequest nmpc_request;
        FMPC_ASSIGN_OR_RETURN(
            nmpc_request.setpoint,
            SetPointsFromRequest(spec, request->set_points(), request->set_point_trajectory(),
                                 options.horizon));
        int64_t end_us = 0;
        if (request->has_window()) {
          FMPC_ASSIGN_OR_RETURN(nmpc_request.history, HistoryFromProto(spec, request->window()));
          end_us = request->window().end_timestamp_us();
        } else {
          FMPC_ASSIGN_OR_RETURN(nmpc_request.history,
                                WindowFromHistorian(*ctx, *snapshot, &end_us));
        }
        nmpc_request.deadline = deadline;
        const std::string key = request->overrides().SerializeAsString();
        return ctx->control->solver().Post(
            [ctx, request, response, reactor, snapshot, options, key, end_us, caller,
             nmpc_request = std::move(nmpc_request)](absl::Status queued) mutable {
              absl::Status result = [&]() -> absl::Status {
                FMPC_RETURN_IF_ERROR(queued);
                FMPC_ASSIGN_OR_RETURN(Nmpc * nmpc, ctx->control->ControllerFor(
                                                       request->model(), snapshot, options, key));
                FMPC_ASSIGN_OR_RETURN(NmpcResult r, nmpc->OptimizeMove(nmpc_request));
                const GuardVerdict guard = GuardPlan(*ctx->control, request->model(), snapshot,
                                                     options, key, nmpc_request, &r);
                ToProto(snapshot->spec, r, response);
                if (guard.action == Guarded::kHeld) {
                  response->set_range_guard_held(true);
                  response->mutable_summary()->set_rung(fmpc::v1::FALLBACK_RUNG_HOLD_LAST_INPUT);
                } else if (guard.action == Guarded::kArxRung) {
                  response->mutable_summary()->set_rung(fmpc::v1::FALLBACK_RUNG_ARX);
                }
                if (!guard.note.empty()) {
                  response->mutable_summary()->set_message(
                      absl::StrCat(guard.note, "; ", response->summary().message()));
                }
                response->set_out_of_range_steps(
                    CheckOutputRange(r.prediction, snapshot->definition.spec).steps);
                response->set_rule_set_version(snapshot->rule_set_version);
                response->set_window_end_timestamp_us(end_us);
                return absl::OkStatus();
              }();
              if (result.ok()) RecordMove(*ctx, *request, caller, *response);
              reactor->Finish(ToGrpcStatus(result));
            },
            deadline);
      }();
      // Post succeeded: the solver thread finishes the call. Otherwise finish here.
      if (!s.ok()) reactor->Finish(ToGrpcStatus(s));
    });
  }
  if (!status.ok()) reactor->Finish(ToGrpcStatus(status));
  return reactor;
}

grpc::ServerUnaryReactor* ControlService::ListMoves(grpc::CallbackServerContext* call,
                                                    const fmpc::v1::ListMovesRequest* request,
                                                    fmpc::v1::ListMovesResponse* response) {
  grpc::ServerUnaryReactor* reactor = call->DefaultReactor();
  absl::Status status =
      AuthorizeCall(*context_, *call, Access::kOperator, "Control.ListMoves").status();
  if (status.ok()) status = CheckModelName(request->model(), "model");
  if (status.ok() && (request->limit() < 0 || request->limit() > kMaxListedMoves)) {
    status = absl::InvalidArgumentError(
        absl::StrCat("limit: must be in [0, ", kMaxListedMoves, "], got ", request->limit()));
  }
  if (status.ok() && request->before_id() < 0) {
    status = absl::InvalidArgumentError(
        absl::StrCat("before_id: must be >= 0 (0 = newest), got ", request->before_id()));
  }
  if (status.ok()) {
    const ServiceContext* ctx = context_;
    status = ctx->storage_queue->TrySubmit([ctx, request, response, reactor] {
      absl::Status s = [&]() -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(
            std::vector<StoredMove> moves,
            ctx->audit->ListMoves(request->model(), request->limit() == 0 ? 100 : request->limit(),
                                  request->before_id()));
        for (const StoredMove& m : moves) {
          fmpc::v1::MoveRecord* record = response->add_moves();
          if (!record->ParseFromString(m.record)) {
            return absl::DataLossError(absl::StrCat("moves: record ", m.id, " does not parse"));
          }
          record->set_id(m.id);
        }
        return absl::OkStatus();
      }();
      reactor->Finish(ToGrpcStatus(s));
    });
  }
  if (!status.ok()) reactor->Finish(ToGrpcStatus(status));
  return reactor;
}

grpc::ServerUnaryReactor* ControlService::ResetController(
    grpc::CallbackServerContext* call, const fmpc::v1::ResetControllerRequest* request,
    fmpc::v1::ResetControllerResponse* response) {
  grpc::ServerUnaryReactor* reactor = call->DefaultReactor();
  absl::Status status =
      AuthorizeCall(*context_, *call, Access::kOperator, "Control.ResetController").status();
  if (status.ok()) status = CheckModelName(request->model(), "model");
  if (status.ok()) {
    const ServiceContext* ctx = context_;
    const auto deadline = SteadyDeadline(*call);
    status = ctx->storage_queue->TrySubmit([ctx, request, response, reactor, deadline] {
      absl::Status s = ctx->repository->GetModel(request->model()).status();
      // The controllers live on the solver thread: forget this one there.
      if (s.ok()) {
        s = ctx->control->solver().Post(
            [ctx, request, response, reactor](const absl::Status& queued) {
              if (queued.ok()) response->set_had_state(ctx->control->Reset(request->model()));
              reactor->Finish(ToGrpcStatus(queued));
            },
            deadline);
      }
      if (!s.ok()) reactor->Finish(ToGrpcStatus(s));
    });
  }
  if (!status.ok()) reactor->Finish(ToGrpcStatus(status));
  return reactor;
}

}  // namespace fmpc
