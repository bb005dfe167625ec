#include "server/control_service.h"

#include "server/call_auth.h"
#include "server/status_mapping.h"

namespace fmpc {

grpc::ServerUnaryReactor* ControlService::Predict(grpc::CallbackServerContext* call,
                                                  const fmpc::v1::PredictRequest* /*request*/,
                                                  fmpc::v1::PredictResponse* /*response*/) {
  grpc::ServerUnaryReactor* reactor = call->DefaultReactor();
  absl::StatusOr<Principal> principal =
      AuthorizeCall(*context_->authenticator, *call, Access::kOperator, "Control.Predict");
  reactor->Finish(ToGrpcStatus(
      principal.ok() ? absl::UnimplementedError(
                           "Predict: the rule predictors are not wired into this server build yet")
                     : principal.status()));
  return reactor;
}

grpc::ServerUnaryReactor* ControlService::OptimizeMove(
    grpc::CallbackServerContext* call, const fmpc::v1::OptimizeMoveRequest* /*request*/,
    fmpc::v1::OptimizeMoveResponse* /*response*/) {
  grpc::ServerUnaryReactor* reactor = call->DefaultReactor();
  absl::StatusOr<Principal> principal =
      AuthorizeCall(*context_->authenticator, *call, Access::kOperator, "Control.OptimizeMove");
  reactor->Finish(ToGrpcStatus(
      principal.ok()
          ? absl::UnimplementedError("OptimizeMove: the NMPC is not wired into this server build yet")
          : principal.status()));
  return reactor;
}

}  // namespace fmpc
