// fmpc.v1.Control on the gRPC callback API: Predict and OptimizeMove, the audit trail of moves
// (ListMoves) and ResetController.
//
// Flow of both (validate → call → map → finish, nothing blocking in a reactor):
//   reactor:        authorize (operator), cheap request checks, hand off to the storage queue;
//   storage queue:  the model's snapshot (ModelCache, read from the store on a miss, or an
//                   explicit version from the store), the request checked against the spec,
//                   the window (from the request, or the historian's latest samples resampled
//                   onto the Ts grid — read-your-writes, because Ingest answers only after
//                   COMMIT), then
//                   Predict: the predictor runs there (no Ipopt) and the call finishes;
//                   OptimizeMove: the solve is posted to the solver thread;
//   solver thread:  the model's Nmpc (kept per model and overrides, rebuilt with a new rule-set
//                   version, for warm starts and the estimator) runs OptimizeMove and the call
//                   finishes.
// Role: operator (or admin).
#ifndef FMPC_SERVER_CONTROL_SERVICE_H_
#define FMPC_SERVER_CONTROL_SERVICE_H_

#include <map>
#include <memory>
#include <string>

#include "core/nmpc/nmpc.h"
#include "core/nmpc/solver_thread.h"
#include "fmpc/v1/control.grpc.pb.h"
#include "server/model_cache.h"
#include "server/service_context.h"

namespace fmpc {

// The solver thread and the controllers it owns. Nmpc objects are created, used and destroyed
// only on the solver thread, so they need no lock.
class ControlEngine {
 public:
  explicit ControlEngine(int queue_capacity);
  ~ControlEngine();

  SolverThread& solver() { return *solver_; }
  // Solver thread only: the controller for this model and these per-call overrides
  // (`options_key`), reused across calls (warm start, observer and bias state) and rebuilt when
  // the model's snapshot changes. Each set of overrides has its own controller, so that an
  // ad-hoc call with other overrides does not disturb a running loop's state; a model keeps at
  // most kControllersPerModel of them (the least recently used goes). With `baseline` the
  // controller runs on the snapshot's ARX (LoadedModel::baseline, which must not be null)
  // instead of its predictor, with its own state.
  absl::StatusOr<Nmpc*> ControllerFor(const std::string& model,
                                      std::shared_ptr<const LoadedModel> snapshot,
                                      const NmpcOptions& options, const std::string& options_key,
                                      bool baseline = false);
  // Solver thread only: forgets every controller of the model (plans, estimates); true if there
  // was one.
  bool Reset(const std::string& model);
  void Shutdown();

  static constexpr int kControllersPerModel = 8;

 private:
  struct Entry {
    std::shared_ptr<const LoadedModel> snapshot;  // keeps the predictor alive
    std::unique_ptr<Nmpc> nmpc;
    int64_t last_used = 0;
  };
  // Solver thread only: model → overrides key → controller.
  std::map<std::string, std::map<std::string, Entry>> controllers_;
  int64_t uses_ = 0;
  std::unique_ptr<SolverThread> solver_;
};

class ControlService final : public fmpc::v1::Control::CallbackService {
 public:
  explicit ControlService(const ServiceContext* context) : context_(context) {}

  grpc::ServerUnaryReactor* Predict(grpc::CallbackServerContext* call,
                                    const fmpc::v1::PredictRequest* request,
                                    fmpc::v1::PredictResponse* response) override;
  grpc::ServerUnaryReactor* OptimizeMove(grpc::CallbackServerContext* call,
                                         const fmpc::v1::OptimizeMoveRequest* request,
                                         fmpc::v1::OptimizeMoveResponse* response) override;
  grpc::ServerUnaryReactor* ListMoves(grpc::CallbackServerContext* call,
                                      const fmpc::v1::ListMovesRequest* request,
                                      fmpc::v1::ListMovesResponse* response) override;
  grpc::ServerUnaryReactor* ResetController(grpc::CallbackServerContext* call,
                                            const fmpc::v1::ResetControllerRequest* request,
                                            fmpc::v1::ResetControllerResponse* response) override;

 private:
  const ServiceContext* context_;
};

}  // namespace fmpc

#endif  // FMPC_SERVER_CONTROL_SERVICE_H_
