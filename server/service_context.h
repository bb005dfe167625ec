// What every service implementation shares: the authenticator, the stores, the workers and the
// limits. Owned by FmpcServer (server.h), which outlives every call; services hold a pointer.
#ifndef FMPC_SERVER_SERVICE_CONTEXT_H_
#define FMPC_SERVER_SERVICE_CONTEXT_H_

#include <atomic>
#include <cstdint>

#include "server/auth.h"
#include "server/work_queue.h"
#include "storage/move_audit.h"
#include "storage/rebuild_locks.h"
#include "storage/rule_set_repository.h"
#include "storage/sample_store.h"

namespace fmpc {

class ModelCache;
class RebuildWorker;
class ControlEngine;
class Metrics;

struct ServiceContext {
  const Authenticator* authenticator = nullptr;
  SampleStore* samples = nullptr;
  RuleSetRepository* repository = nullptr;
  MoveAudit* audit = nullptr;
  // One rebuild of a model at a time, across every replica on the database.
  RebuildLocks* rebuild_locks = nullptr;
  std::int64_t audit_moves_per_model = 10'000;
  // SQLite reads and repository calls (which block) run here, never in a reactor.
  WorkQueue* storage_queue = nullptr;
  ModelCache* models = nullptr;
  RebuildWorker* rebuilds = nullptr;
  ControlEngine* control = nullptr;
  Metrics* metrics = nullptr;  // never null in a running server
  int max_horizon = 200;
  // In-flight Ingest batches per stream before the reactor stops reading (backpressure).
  int ingest_batches_in_flight_per_stream = 4;
  // False until the database and the active rule sets are loaded, and again while draining.
  std::atomic<bool>* ready = nullptr;
};

}  // namespace fmpc

#endif  // FMPC_SERVER_SERVICE_CONTEXT_H_
