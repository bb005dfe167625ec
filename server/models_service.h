// fmpc.v1.Models on the gRPC callback API. Every call runs its repository work on the storage
// work queue; RebuildRuleSet is one reactor per call fed by the RebuildWorker (rebuild_worker.h).
// Roles: admin for changes (Create/Delete/Rebuild/Activate/Rollback); operator or admin for
// reads (Get/List/ListRuleSets).
#ifndef FMPC_SERVER_MODELS_SERVICE_H_
#define FMPC_SERVER_MODELS_SERVICE_H_

#include "fmpc/v1/models.grpc.pb.h"
#include "server/service_context.h"

namespace fmpc {

class ModelsService final : public fmpc::v1::Models::CallbackService {
 public:
  explicit ModelsService(const ServiceContext* context) : context_(context) {}

  grpc::ServerUnaryReactor* CreateModel(grpc::CallbackServerContext* call,
                                        const fmpc::v1::CreateModelRequest* request,
                                        fmpc::v1::Model* response) override;
  grpc::ServerUnaryReactor* GetModel(grpc::CallbackServerContext* call,
                                     const fmpc::v1::GetModelRequest* request,
                                     fmpc::v1::Model* response) override;
  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* call,
                                       const fmpc::v1::ListModelsRequest* request,
                                       fmpc::v1::ListModelsResponse* response) override;
  grpc::ServerUnaryReactor* DeleteModel(grpc::CallbackServerContext* call,
                                        const fmpc::v1::DeleteModelRequest* request,
                                        fmpc::v1::DeleteModelResponse* response) override;
  grpc::ServerWriteReactor<fmpc::v1::RebuildEvent>* RebuildRuleSet(
      grpc::CallbackServerContext* call, const fmpc::v1::RebuildRuleSetRequest* request) override;
  grpc::ServerUnaryReactor* ListRuleSets(grpc::CallbackServerContext* call,
                                         const fmpc::v1::ListRuleSetsRequest* request,
                                         fmpc::v1::ListRuleSetsResponse* response) override;
  grpc::ServerUnaryReactor* ActivateRuleSet(grpc::CallbackServerContext* call,
                                            const fmpc::v1::ActivateRuleSetRequest* request,
                                            fmpc::v1::ActivationResponse* response) override;
  grpc::ServerUnaryReactor* RollbackRuleSet(grpc::CallbackServerContext* call,
                                            const fmpc::v1::RollbackRuleSetRequest* request,
                                            fmpc::v1::ActivationResponse* response) override;

 private:
  const ServiceContext* context_;
};

}  // namespace fmpc

#endif  // FMPC_SERVER_MODELS_SERVICE_H_
