// The one thread that runs every Ipopt solve in a process (docs/DESIGN.md §6: Ipopt 3.11.9
// with MUMPS is not thread-safe), behind a bounded FIFO queue.
//
// Callers (the gRPC reactors, the plant loops) never block on a solve: Submit enqueues and
// returns at once; the result arrives through a callback run on the solver thread, or through
// a std::future. Each request has a deadline: a request still queued at its deadline is not
// solved (DEADLINE_EXCEEDED); a request that starts before it gets the remaining time as its
// solve budget (NmpcRequest::deadline, which Nmpc honours).
//
// Statuses from Submit/Post: RESOURCE_EXHAUSTED when the queue holds queue_capacity requests,
// FAILED_PRECONDITION after Shutdown. Statuses delivered to a task/callback: OK (run it),
// DEADLINE_EXCEEDED (expired while queued), CANCELLED (the thread shut down first).
//
// Callbacks run on the solver thread: keep them short and never call back into this
// SolverThread's destructor from one. An exception escaping a task is swallowed (the thread
// keeps serving); tasks should not throw. An Nmpc submitted here must not be used from another
// thread meanwhile, and must outlive the request. Pure C++ threads, no I/O.
//
// Thread-safety: Submit, Post, queue_depth and Shutdown may be called from any thread.
#ifndef FMPC_CORE_NMPC_SOLVER_THREAD_H_
#define FMPC_CORE_NMPC_SOLVER_THREAD_H_

#include <chrono>
#include <deque>
#include <functional>
#include <future>
#include <thread>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "core/nmpc/nmpc.h"

namespace fmpc {

class SolverThread {
 public:
  using Clock = std::chrono::steady_clock;
  // Runs on the solver thread, exactly once, with OK (do the work), DEADLINE_EXCEEDED or
  // CANCELLED (do not).
  using Task = std::function<void(absl::Status)>;
  using Callback = std::function<void(absl::StatusOr<NmpcResult>)>;

  struct Options {
    int queue_capacity = 64;  // requests waiting (not counting the one running), ≥ 1
  };

  SolverThread();
  explicit SolverThread(Options options);
  // Shutdown(), then joins.
  ~SolverThread();
  SolverThread(const SolverThread&) = delete;
  SolverThread& operator=(const SolverThread&) = delete;

  // Any solver work (e.g. the physical model's eq. 5 identification with Ipopt).
  absl::Status Post(Task task, Clock::time_point deadline);

  // nmpc->OptimizeMove(request) on the solver thread; `done` receives its result, or
  // DEADLINE_EXCEEDED / CANCELLED as above. The request's deadline is the queue deadline.
  absl::Status Submit(Nmpc* nmpc, NmpcRequest request, Callback done);
  // The same, as a future.
  absl::StatusOr<std::future<absl::StatusOr<NmpcResult>>> Submit(Nmpc* nmpc, NmpcRequest request);

  // Requests waiting (not counting the one running).
  int queue_depth() const;

  // Stops accepting work, cancels what is queued (CANCELLED, on the solver thread), lets the
  // running request finish. Idempotent.
  void Shutdown();

 private:
  struct Item {
    Task task;
    Clock::time_point deadline;
  };

  void Run();
  bool ReadyLocked() const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  const Options options_;
  mutable absl::Mutex mu_;
  std::deque<Item> queue_ ABSL_GUARDED_BY(mu_);
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::thread thread_;
};

}  // namespace fmpc

#endif  // FMPC_CORE_NMPC_SOLVER_THREAD_H_
