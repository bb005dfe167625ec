#include "core/nmpc/solver_thread.h"

#include <memory>
#include <utility>

#include "absl/strings/str_cat.h"

namespace fmpc {

SolverThread::SolverThread() : SolverThread(Options()) {}

SolverThread::SolverThread(Options options) : options_(options) {
  thread_ = std::thread([this] { Run(); });
}

SolverThread::~SolverThread() {
  Shutdown();
  if (thread_.joinable()) thread_.join();
}

void SolverThread::Shutdown() {
  absl::MutexLock lock(&mu_);
  stopping_ = true;
}

int SolverThread::queue_depth() const {
  absl::MutexLock lock(&mu_);
  return static_cast<int>(queue_.size());
}

absl::Status SolverThread::Post(Task task, Clock::time_point deadline) {
  absl::MutexLock lock(&mu_);
  if (stopping_) return absl::FailedPreconditionError("solver thread: shut down");
  const int capacity = options_.queue_capacity < 1 ? 1 : options_.queue_capacity;
  if (static_cast<int>(queue_.size()) >= capacity) {
    return absl::ResourceExhaustedError(
        absl::StrCat("solver queue: full (", capacity, " requests waiting)"));
  }
  queue_.push_back(Item{std::move(task), deadline});
  return absl::OkStatus();
}

absl::Status SolverThread::Submit(Nmpc* nmpc, NmpcRequest request, Callback done) {
  if (nmpc == nullptr) return absl::InvalidArgumentError("nmpc: must not be null");
  const Clock::time_point deadline = request.deadline;
  auto shared_request = std::make_shared<NmpcRequest>(std::move(request));
  return Post(
      [nmpc, shared_request, done = std::move(done)](const absl::Status& status) {
        if (!status.ok()) {
          done(status);
          return;
        }
        done(nmpc->OptimizeMove(*shared_request));
      },
      deadline);
}

absl::StatusOr<std::future<absl::StatusOr<NmpcResult>>> SolverThread::Submit(Nmpc* nmpc,
                                                                             NmpcRequest request) {
  auto promise = std::make_shared<std::promise<absl::StatusOr<NmpcResult>>>();
  std::future<absl::StatusOr<NmpcResult>> future = promise->get_future();
  const absl::Status status = Submit(
      nmpc, std::move(request),
      [promise](absl::StatusOr<NmpcResult> result) { promise->set_value(std::move(result)); });
  if (!status.ok()) return status;
  return future;
}

bool SolverThread::ReadyLocked() const { return stopping_ || !queue_.empty(); }

void SolverThread::Run() {
  for (;;) {
    Item item;
    bool cancelled = false;
    {
      absl::MutexLock lock(&mu_);
      mu_.Await(absl::Condition(this, &SolverThread::ReadyLocked));
      if (queue_.empty()) return;  // stopping, and nothing left to cancel
      item = std::move(queue_.front());
      queue_.pop_front();
      cancelled = stopping_;
    }
    absl::Status start;
    if (cancelled) {
      start = absl::CancelledError("solver thread: shut down before the request started");
    } else if (Clock::now() >= item.deadline) {
      start = absl::DeadlineExceededError("solver queue: deadline passed while queued");
    }
    // A task that throws must not take the one solver thread (and every later caller) down.
    try {
      item.task(std::move(start));
    } catch (...) {
    }
  }
}

}  // namespace fmpc
