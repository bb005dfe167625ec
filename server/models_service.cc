#include "server/models_service.h"

#include <spdlog/spdlog.h>

#include <string>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "server/model_cache.h"
#include "server/models_conversion.h"
#include "server/rebuild_worker.h"
#include "server/rule_set_builder.h"
#include "server/unary_call.h"

namespace fmpc {

using fmpc::v1::ActivationResponse;

namespace {

// The validation stored with `version`, so that an activation shows the numbers its rebuild
// reported (versions stored before validation existed have none).
absl::Status SetActiveValidation(const ServiceContext& ctx, const std::string& model,
                                 int64_t version, ActivationResponse* response) {
  if (version == 0) return absl::OkStatus();
  FMPC_ASSIGN_OR_RETURN(std::vector<RuleSetInfo> sets, ctx.repository->ListRuleSets(model));
  for (const RuleSetInfo& set : sets) {
    if (set.version == version && !set.validation.empty()) {
      (void)response->mutable_validation()->ParseFromString(set.validation);
    }
  }
  return absl::OkStatus();
}

}  // namespace

grpc::ServerUnaryReactor* ModelsService::CreateModel(grpc::CallbackServerContext* call,
                                                     const fmpc::v1::CreateModelRequest* request,
                                                     fmpc::v1::Model* response) {
  const ServiceContext* ctx = context_;
  return RunUnaryOnStorage(
      *ctx, call, Access::kAdmin, "Models.CreateModel",
      [&] {
        if (!request->has_spec()) return absl::InvalidArgumentError("spec: required");
        return ValidateModelSpec(request->spec());
      },
      [ctx, request, response]() -> absl::Status {
        fmpc::v1::ModelSpec spec = WithServerDefaults(request->spec());
        fmpc::v1::OrdersChoice orders;
        const bool choose_orders = spec.output_order() == 0 && spec.input_order() == 0;
        if (choose_orders) {
          FMPC_ASSIGN_OR_RETURN(orders, ChooseSpecOrders(*ctx, &spec));
        }
        FMPC_ASSIGN_OR_RETURN(ModelRecord record,
                              ctx->repository->CreateModel(spec.name(), spec.SerializeAsString(),
                                                           ModelTagUnits(spec)));
        FMPC_RETURN_IF_ERROR(ctx->models->Reload(*ctx->repository, spec.name()));
        spdlog::info("event=model_created model={} ny={} nu={} ts_s={} n={} m={}{}", spec.name(),
                     spec.outputs_size(), spec.inputs_size(), spec.sample_period_s(),
                     spec.output_order(), spec.input_order(),
                     choose_orders ? " orders=chosen_from_history" : "");
        FMPC_RETURN_IF_ERROR(ToProto(record, response));
        if (choose_orders) *response->mutable_orders_choice() = std::move(orders);
        return absl::OkStatus();
      });
}

grpc::ServerUnaryReactor* ModelsService::GetModel(grpc::CallbackServerContext* call,
                                                  const fmpc::v1::GetModelRequest* request,
                                                  fmpc::v1::Model* response) {
  const ServiceContext* ctx = context_;
  return RunUnaryOnStorage(
      *ctx, call, Access::kModelRead, "Models.GetModel",
      [&] { return CheckModelName(request->name(), "name"); },
      [ctx, request, response]() -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(ModelRecord record, ctx->repository->GetModel(request->name()));
        return ToProto(record, response);
      });
}

grpc::ServerUnaryReactor* ModelsService::ListModels(grpc::CallbackServerContext* call,
                                                    const fmpc::v1::ListModelsRequest* /*request*/,
                                                    fmpc::v1::ListModelsResponse* response) {
  const ServiceContext* ctx = context_;
  return RunUnaryOnStorage(
      *ctx, call, Access::kModelRead, "Models.ListModels", [] { return absl::OkStatus(); },
      [ctx, response]() -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(std::vector<ModelRecord> records, ctx->repository->ListModels());
        for (const ModelRecord& record : records) {
          FMPC_RETURN_IF_ERROR(ToProto(record, response->add_models()));
        }
        return absl::OkStatus();
      });
}

grpc::ServerUnaryReactor* ModelsService::DeleteModel(grpc::CallbackServerContext* call,
                                                     const fmpc::v1::DeleteModelRequest* request,
                                                     fmpc::v1::DeleteModelResponse* response) {
  const ServiceContext* ctx = context_;
  return RunUnaryOnStorage(
      *ctx, call, Access::kAdmin, "Models.DeleteModel",
      [&] { return CheckModelName(request->name(), "name"); },
      [ctx, request, response]() -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(int64_t deleted, ctx->repository->DeleteModel(request->name()));
        ctx->models->Erase(request->name());
        response->set_rule_sets_deleted(deleted);
        spdlog::info("event=model_deleted model={} rule_sets={}", request->name(), deleted);
        return absl::OkStatus();
      });
}

grpc::ServerUnaryReactor* ModelsService::ListRuleSets(grpc::CallbackServerContext* call,
                                                      const fmpc::v1::ListRuleSetsRequest* request,
                                                      fmpc::v1::ListRuleSetsResponse* response) {
  const ServiceContext* ctx = context_;
  return RunUnaryOnStorage(
      *ctx, call, Access::kModelRead, "Models.ListRuleSets",
      [&] { return CheckModelName(request->model(), "model"); },
      [ctx, request, response]() -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(std::vector<RuleSetInfo> sets,
                              ctx->repository->ListRuleSets(request->model()));
        for (const RuleSetInfo& info : sets) {
          ToProto(info, response->add_rule_sets());
          if (info.active) response->set_active_version(info.version);
        }
        return absl::OkStatus();
      });
}

grpc::ServerUnaryReactor* ModelsService::ActivateRuleSet(
    grpc::CallbackServerContext* call, const fmpc::v1::ActivateRuleSetRequest* request,
    ActivationResponse* response) {
  const ServiceContext* ctx = context_;
  return RunUnaryOnStorage(
      *ctx, call, Access::kAdmin, "Models.ActivateRuleSet",
      [&] {
        FMPC_RETURN_IF_ERROR(CheckModelName(request->model(), "model"));
        if (request->version() < 1) {
          return absl::InvalidArgumentError(
              absl::StrCat("version: must be >= 1, got ", request->version()));
        }
        return absl::OkStatus();
      },
      [ctx, request, response]() -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(
            Activation a, ctx->repository->ActivateRuleSet(request->model(), request->version()));
        // The swap happens after the commit: a crash in between leaves the file authoritative.
        FMPC_RETURN_IF_ERROR(ctx->models->Reload(*ctx->repository, request->model()));
        response->set_active_version(a.active_version);
        response->set_previous_version(a.previous_version);
        FMPC_RETURN_IF_ERROR(
            SetActiveValidation(*ctx, request->model(), a.active_version, response));
        spdlog::info("event=rule_set_activated model={} version={} previous={}", request->model(),
                     a.active_version, a.previous_version);
        return absl::OkStatus();
      });
}

grpc::ServerUnaryReactor* ModelsService::RollbackRuleSet(
    grpc::CallbackServerContext* call, const fmpc::v1::RollbackRuleSetRequest* request,
    ActivationResponse* response) {
  const ServiceContext* ctx = context_;
  return RunUnaryOnStorage(
      *ctx, call, Access::kAdmin, "Models.RollbackRuleSet",
      [&] { return CheckModelName(request->model(), "model"); },
      [ctx, request, response]() -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(Activation a, ctx->repository->RollbackRuleSet(request->model()));
        FMPC_RETURN_IF_ERROR(ctx->models->Reload(*ctx->repository, request->model()));
        response->set_active_version(a.active_version);
        response->set_previous_version(a.previous_version);
        FMPC_RETURN_IF_ERROR(
            SetActiveValidation(*ctx, request->model(), a.active_version, response));
        spdlog::info("event=rule_set_rolled_back model={} version={} previous={}", request->model(),
                     a.active_version, a.previous_version);
        return absl::OkStatus();
      });
}

grpc::ServerWriteReactor<fmpc::v1::RebuildEvent>* ModelsService::RebuildRuleSet(
    grpc::CallbackServerContext* call, const fmpc::v1::RebuildRuleSetRequest* request) {
  return StartRebuildReactor(*context_, call, request);
}

}  // namespace fmpc
