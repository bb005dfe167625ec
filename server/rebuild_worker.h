// RebuildRuleSet: a server-streaming reactor fed by the rebuild worker (one background thread
// behind a bounded queue, ServiceContext::rebuilds). The pipeline itself — samples from the
// historian → core/timeseries alignment onto the Ts grid → R1 and R2 → τ → BLOBs stored and
// activated in one transaction → the in-memory set swapped — is a RuleSetBuilder
// (server/rule_set_builder.h), so this file only deals with streaming, progress and
// cancellation.
//
// Progress: the builder reports (phase, fraction, message); the reactor writes them in order,
// coalescing consecutive events of one phase when the client reads slower than they come (the
// stream never holds more than a few unsent events). The last message is exactly one
// RebuildEvent.done. Cancellation: a client cancel (or deadline) sets a flag the builder polls
// between steps; it then stops with CANCELLED and writes nothing.
//
// Thread-safety: RebuildWorker's methods may be called from any thread.
#ifndef FMPC_SERVER_REBUILD_WORKER_H_
#define FMPC_SERVER_REBUILD_WORKER_H_

#include <grpcpp/support/server_callback.h>

#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "fmpc/v1/models.pb.h"
#include "server/service_context.h"
#include "server/work_queue.h"

namespace fmpc {

// What a build reports to its caller while it runs.
class RebuildProgressSink {
 public:
  virtual ~RebuildProgressSink() = default;
  // fraction in [0, 1] within `phase`.
  virtual void Report(fmpc::v1::RebuildPhase phase, double fraction,
                      const std::string& message) = 0;
  // True once the client has gone away: stop, write nothing, return CANCELLED.
  virtual bool Cancelled() const = 0;
};

// Runs one build on the worker thread (blocking is fine there). Returns the statistics of the
// stored version, or FAILED_PRECONDITION (too little history, or the model's rebuild lock is
// held by a rebuild elsewhere, named in the message), NOT_FOUND (model), CANCELLED,
// UNIMPLEMENTED (engine not wired), INTERNAL.
using RuleSetBuilder = std::function<absl::StatusOr<fmpc::v1::BuildStatistics>(
    const ServiceContext& context, const fmpc::v1::RebuildRuleSetRequest& request,
    RebuildProgressSink& sink)>;

class RebuildWorker {
 public:
  RebuildWorker(int queue_capacity, RuleSetBuilder builder)
      : queue_("rebuild", 1, queue_capacity), builder_(std::move(builder)) {}

  // Queues a job; RESOURCE_EXHAUSTED when `queue_capacity` builds are already waiting.
  absl::Status TrySubmit(std::function<void()> job) { return queue_.TrySubmit(std::move(job)); }
  const RuleSetBuilder& builder() const { return builder_; }
  // Lets the running and queued builds finish (they notice cancellation), joins the thread.
  void Shutdown() { queue_.Shutdown(); }

 private:
  WorkQueue queue_;
  RuleSetBuilder builder_;
};

// The Models.RebuildRuleSet handler body: authorizes, validates, queues the build and returns
// the reactor that streams its events.
grpc::ServerWriteReactor<fmpc::v1::RebuildEvent>* StartRebuildReactor(
    const ServiceContext& context, grpc::CallbackServerContext* call,
    const fmpc::v1::RebuildRuleSetRequest* request);

}  // namespace fmpc

#endif  // FMPC_SERVER_REBUILD_WORKER_H_
