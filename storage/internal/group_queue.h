// The bounded queue in front of a store's writer thread, shared by the SQLite and the PostgreSQL
// writers: producers push weighted items (weight = samples), the writer takes everything queued
// up to a group weight and commits it as one transaction (group commit).
//
// Bounded by weight: Push either waits for room up to a timeout or refuses with
// RESOURCE_EXHAUSTED. An item heavier than the bound is admitted when the queue is empty, so
// nothing is refused for its size alone. After Stop, Push refuses with UNAVAILABLE and NextGroup
// drains what is queued, then returns an empty group.
//
// Thread-safety: every method may be called from any thread.
#ifndef FMPC_STORAGE_INTERNAL_GROUP_QUEUE_H_
#define FMPC_STORAGE_INTERNAL_GROUP_QUEUE_H_

#include <cstdint>
#include <deque>
#include <functional>
#include <string>
#include <utility>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/synchronization/mutex.h"
#include "absl/synchronization/notification.h"
#include "absl/time/time.h"

namespace fmpc::internal {

// The bounds both stores take from their options; INVALID_ARGUMENT naming the option.
inline absl::Status ValidateQueueBounds(int64_t max_queued_samples, int64_t max_group_samples,
                                        absl::Duration enqueue_timeout) {
  if (max_queued_samples < 1) {
    return absl::InvalidArgumentError("max_queued_samples: must be >= 1, got " +
                                      std::to_string(max_queued_samples));
  }
  if (max_group_samples < 1) {
    return absl::InvalidArgumentError("max_group_samples: must be >= 1, got " +
                                      std::to_string(max_group_samples));
  }
  if (enqueue_timeout < absl::ZeroDuration()) {
    return absl::InvalidArgumentError("enqueue_timeout: must be >= 0");
  }
  return absl::OkStatus();
}

// A writer's queue bounds, as a store takes them from its options (max_queued_samples,
// max_group_samples, enqueue_timeout).
struct QueueBounds {
  int64_t max_queued_weight = 1'000'000;               // Samples waiting, summed over operations.
  int64_t max_group_weight = 1'000'000;                // Samples per transaction (at least one op).
  absl::Duration enqueue_timeout = absl::Seconds(10);  // Blocking writes wait this long for room.
};

// Item: movable, with an `int64_t weight` member (>= 1).
template <typename Item>
class GroupQueue {
 public:
  explicit GroupQueue(const QueueBounds& bounds)
      : max_queued_(bounds.max_queued_weight), max_group_(bounds.max_group_weight) {}

  // Queues `item` (moved from only when OK), waiting up to `wait` for room.
  absl::Status Push(Item& item, absl::Duration wait) {
    absl::MutexLock lock(&mu_);
    const absl::Time deadline = absl::Now() + wait;
    while (!HasRoom(item.weight) && !room_.WaitWithDeadline(&mu_, deadline)) {
    }
    if (stopping_) return absl::UnavailableError("storage: the store is shutting down");
    if (!HasRoom(item.weight)) {
      return absl::ResourceExhaustedError("storage: writer queue full (" +
                                          std::to_string(queued_weight_) + " samples waiting, " +
                                          "limit " + std::to_string(max_queued_) + ")");
    }
    queued_weight_ += item.weight;
    queue_.push_back(std::move(item));
    work_.Signal();
    return absl::OkStatus();
  }

  // The next group, blocking until there is one or until `wake` passes (then possibly empty
  // while not stopped, so that the writer can do timed chores). Empty and stopped() once drained.
  std::deque<Item> NextGroup(absl::Time wake = absl::InfiniteFuture()) {
    std::deque<Item> group;
    absl::MutexLock lock(&mu_);
    while (!stopping_ && queue_.empty() && !work_.WaitWithDeadline(&mu_, wake)) {
    }
    int64_t weight = 0;
    while (!queue_.empty() && (group.empty() || weight + queue_.front().weight <= max_group_)) {
      weight += queue_.front().weight;
      group.push_back(std::move(queue_.front()));
      queue_.pop_front();
    }
    queued_weight_ -= weight;  // Waiting producers may enqueue while this group commits.
    room_.SignalAll();
    return group;
  }

  void Stop() {
    absl::MutexLock lock(&mu_);
    stopping_ = true;
    work_.Signal();
    room_.SignalAll();
  }

  bool drained_and_stopped() const {
    absl::MutexLock lock(&mu_);
    return stopping_ && queue_.empty();
  }

 private:
  bool HasRoom(int64_t weight) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    return stopping_ || queue_.empty() || queued_weight_ + weight <= max_queued_;
  }

  const int64_t max_queued_;
  const int64_t max_group_;
  mutable absl::Mutex mu_;
  std::deque<Item> queue_ ABSL_GUARDED_BY(mu_);
  int64_t queued_weight_ ABSL_GUARDED_BY(mu_) = 0;
  bool stopping_ ABSL_GUARDED_BY(mu_) = false;
  absl::CondVar work_;  // Signalled when an item is queued or shutdown begins.
  absl::CondVar room_;  // Signalled when queue weight drops or shutdown begins.
};

// What a store's writer queues: an operation, its weight (samples, at least 1) and the callback
// that receives its status, after COMMIT or at once with a refusal.
template <typename Op>
struct WriteItem {
  Op op;
  int64_t weight = 1;
  std::function<void(absl::Status)> done;
};

// Queues `item`, waiting up to `wait` for room; a refusal goes to the item's `done` at once and
// is returned.
template <typename Item>
absl::Status PushOrRefuse(GroupQueue<Item>& queue, Item item, absl::Duration wait) {
  absl::Status queued = queue.Push(item, wait);
  if (!queued.ok()) item.done(queued);
  return queued;
}

// The blocking form of a writer's Submit: calls `submit` with a `done` callback, waits until
// that ran and returns its status.
inline absl::Status WaitForDone(
    const std::function<void(std::function<void(absl::Status)>)>& submit) {
  absl::Notification finished;
  absl::Status result;
  submit([&](absl::Status s) {
    result = std::move(s);
    finished.Notify();
  });
  finished.WaitForNotification();
  return result;
}

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_INTERNAL_GROUP_QUEUE_H_
