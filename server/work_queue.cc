#include "server/work_queue.h"

#include <utility>

#include "absl/strings/str_cat.h"

namespace fmpc {

WorkQueue::WorkQueue(std::string name, int threads, int capacity)
    : name_(std::move(name)), capacity_(capacity) {
  threads_.reserve(static_cast<std::size_t>(threads));
  for (int i = 0; i < threads; ++i) threads_.emplace_back([this] { Run(); });
}

WorkQueue::~WorkQueue() { Shutdown(); }

absl::Status WorkQueue::TrySubmit(std::function<void()> job) {
  absl::MutexLock lock(&mu_);
  if (stopping_) {
    return absl::UnavailableError(absl::StrCat("server: shutting down (queue '", name_, "')"));
  }
  if (static_cast<int>(jobs_.size()) >= capacity_) {
    return absl::ResourceExhaustedError(
        absl::StrCat("server: queue '", name_, "' is full (", capacity_, " jobs); retry later"));
  }
  jobs_.push_back(std::move(job));
  return absl::OkStatus();
}

void WorkQueue::Shutdown() {
  {
    absl::MutexLock lock(&mu_);
    if (stopping_ && threads_.empty()) return;
    stopping_ = true;
  }
  for (std::thread& t : threads_) {
    if (t.joinable()) t.join();
  }
  threads_.clear();
}

int WorkQueue::pending() const {
  absl::MutexLock lock(&mu_);
  return static_cast<int>(jobs_.size());
}

void WorkQueue::Run() {
  for (;;) {
    std::function<void()> job;
    {
      absl::MutexLock lock(&mu_);
      mu_.Await(absl::Condition(
          +[](WorkQueue* q)
               ABSL_EXCLUSIVE_LOCKS_REQUIRED(q->mu_) { return q->stopping_ || !q->jobs_.empty(); },
          this));
      if (jobs_.empty()) return;  // stopping and drained
      job = std::move(jobs_.front());
      jobs_.pop_front();
    }
    job();
  }
}

}  // namespace fmpc
