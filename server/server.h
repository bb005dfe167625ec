// FmpcServer: the whole service in one object — start here. It opens the store — the SQLite
// file (storage/sqlite_store.h) or a PostgreSQL database that several replicas share
// (storage/postgres/pg_store.h) — loads every model and its active rule set into the
// ModelCache, and serves fmpc.v1.Historian, fmpc.v1.Models, fmpc.v1.Control,
// grpc.health.v1.Health and server reflection on one port.
//
// Lifecycle:
//   Start      validate config → open store → listen (health NOT_SERVING) → load models →
//              (PostgreSQL) start the model refresher → health SERVING. Errors: the config's
//              INVALID_ARGUMENT / FAILED_PRECONDITION (listen policy), the store's Open errors,
//              UNAVAILABLE when the port cannot be bound.
//   Shutdown   health NOT_SERVING → stop accepting calls and let in-flight ones finish (up to
//              `grace`, then cancel them) → stop the model refresher, the rebuild worker (a running
//              build sees the cancel and writes nothing), the storage queue and the solver thread →
//              close the store, which commits everything queued and checkpoints. Idempotent.
// Tests run it in-process on "127.0.0.1:0" and read port().
//
// Threads: gRPC's callback threads run the reactors, which never block; one storage work
// queue (2 threads) for store reads and repository calls; one rebuild thread; one solver
// thread (all Ipopt solves); the store's own writer thread; with PostgreSQL, one thread that
// reads the other replicas' model changes every [storage] refresh_ms (model_refresher.h).
// Thread-safety: port() any time; Shutdown from one thread (the signal handler thread).
#ifndef FMPC_SERVER_SERVER_H_
#define FMPC_SERVER_SERVER_H_

#include <grpcpp/server.h>

#include <atomic>
#include <memory>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "server/config.h"

namespace fmpc {

class FmpcServer {
 public:
  static absl::StatusOr<std::unique_ptr<FmpcServer>> Start(const ServerConfig& config);

  ~FmpcServer();  // Shutdown(absl::Seconds(5)) if still running
  FmpcServer(const FmpcServer&) = delete;
  FmpcServer& operator=(const FmpcServer&) = delete;

  // The bound TCP port (the chosen one when the config said port 0).
  int port() const { return port_; }
  // The HTTP port (GET /metrics), 0 when off.
  int http_port() const;
  void Shutdown(absl::Duration grace);

 private:
  struct State;
  explicit FmpcServer(std::unique_ptr<State> state);
  // The steps of Start, in order.
  static void MakeServices(const ServerConfig& config, State* state);
  static absl::Status StartGrpc(const ServerConfig& config, State* state, int* port);
  static absl::Status StartHttp(const ServerConfig& config, State* state);

  std::unique_ptr<State> state_;
  int port_ = 0;
  bool shut_down_ = false;
};

}  // namespace fmpc

#endif  // FMPC_SERVER_SERVER_H_
