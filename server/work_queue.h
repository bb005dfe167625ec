// WorkQueue: a fixed set of worker threads behind a bounded queue, for work a gRPC reactor must
// not do itself (SQLite reads and repository calls, rule-set decoding). A full queue is an
// immediate RESOURCE_EXHAUSTED — callers never wait for room — so an overloaded server answers
// fast instead of piling up calls.
//
// Jobs run in submission order per worker; a job must not throw. Shutdown() lets the queued
// jobs finish (drain), then joins the threads; TrySubmit after Shutdown is UNAVAILABLE.
// Thread-safety: every method may be called from any thread.
#ifndef FMPC_SERVER_WORK_QUEUE_H_
#define FMPC_SERVER_WORK_QUEUE_H_

#include <deque>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"

namespace fmpc {

class WorkQueue {
 public:
  // `name` appears in RESOURCE_EXHAUSTED messages ("queue 'storage' is full (64 jobs)").
  WorkQueue(std::string name, int threads, int capacity);
  ~WorkQueue();  // Shutdown()

  WorkQueue(const WorkQueue&) = delete;
  WorkQueue& operator=(const WorkQueue&) = delete;

  absl::Status TrySubmit(std::function<void()> job);
  void Shutdown();

  int pending() const;

 private:
  void Run();

  const std::string name_;
  const int capacity_;
  mutable absl::Mutex mu_;
  std::deque<std::function<void()>> jobs_ ABSL_GUARDED_BY(mu_);
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  std::vector<std::thread> threads_;
};

}  // namespace fmpc

#endif  // FMPC_SERVER_WORK_QUEUE_H_
