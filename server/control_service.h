// fmpc.v1.Control on the gRPC callback API: Predict and OptimizeMove. Both read the model's
// snapshot from the ModelCache (no lock held while predicting), take the window from the request
// or from the historian (a storage read on the storage queue; read-your-writes because Ingest
// answers only after COMMIT), and run the prediction or the NMPC solve on the solver thread.
// Role: operator (or admin).
#ifndef FMPC_SERVER_CONTROL_SERVICE_H_
#define FMPC_SERVER_CONTROL_SERVICE_H_

#include "fmpc/v1/control.grpc.pb.h"
#include "server/service_context.h"

namespace fmpc {

class ControlService final : public fmpc::v1::Control::CallbackService {
 public:
  explicit ControlService(const ServiceContext* context) : context_(context) {}

  grpc::ServerUnaryReactor* Predict(grpc::CallbackServerContext* call,
                                    const fmpc::v1::PredictRequest* request,
                                    fmpc::v1::PredictResponse* response) override;
  grpc::ServerUnaryReactor* OptimizeMove(grpc::CallbackServerContext* call,
                                         const fmpc::v1::OptimizeMoveRequest* request,
                                         fmpc::v1::OptimizeMoveResponse* response) override;

 private:
  const ServiceContext* context_;
};

}  // namespace fmpc

#endif  // FMPC_SERVER_CONTROL_SERVICE_H_
