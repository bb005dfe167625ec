#include "storage/postgres/internal/pg_writer.h"

#include <algorithm>
#include <chrono>
#include <random>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"

namespace fmpc::internal {

PgWriter::PgWriter(std::unique_ptr<PgConn> conn, PgWriterOptions options)
    : options_(std::move(options)), conn_(std::move(conn)), queue_(options_.queue) {
  thread_ = std::thread([this] { Loop(); });
}

PgWriter::~PgWriter() {
  queue_.Stop();
  thread_.join();
}

absl::Status PgWriter::Submit(Op op, int64_t weight, absl::Duration wait, Done done, Kind kind) {
  return PushOrRefuse(
      queue_, Item{{std::move(op), std::max<int64_t>(weight, 1), std::move(done)}, kind}, wait);
}

absl::Status PgWriter::Run(Op op, int64_t weight, Kind kind) {
  // A refusal reaches `done` too.
  return WaitForDone([&](Done done) {
    (void)Submit(std::move(op), weight, options_.queue.enqueue_timeout, std::move(done), kind);
  });
}

void PgWriter::Loop() {
  absl::Time next_chore = absl::Now();
  for (;;) {
    if (options_.chore && absl::Now() >= next_chore) {
      if (conn_->ok() || conn_->Reconnect().ok()) options_.chore(*conn_);
      next_chore = absl::Now() + options_.chore_period;
    }
    std::deque<Item> group = queue_.NextGroup(options_.chore ? next_chore : absl::InfiniteFuture());
    if (group.empty()) {
      if (queue_.drained_and_stopped()) return;
      continue;
    }
    // Schema items first, each committed alone; then the data as one transaction.
    std::deque<Item> data;
    for (Item& item : group) {
      if (item.kind == Kind::kData) {
        data.push_back(std::move(item));
        continue;
      }
      std::deque<Item> alone;
      alone.push_back(std::move(item));
      std::vector<absl::Status> status = RunTransaction(alone);
      alone.front().done(std::move(status.front()));
    }
    if (data.empty()) continue;
    std::vector<absl::Status> statuses = RunTransaction(data);
    for (size_t i = 0; i < data.size(); ++i) data[i].done(std::move(statuses[i]));
  }
}

absl::Status PgWriter::RunInSavepoint(const Op& op) {
  absl::Status s = conn_->Exec("SAVEPOINT op", "storage: savepoint");
  if (s.ok()) s = op(*conn_);
  if (s.ok()) return conn_->Exec("RELEASE SAVEPOINT op", "storage: release savepoint");
  // Undo this operation only; the rest of the group still commits.
  if (conn_->ok()) {
    (void)conn_->Exec("ROLLBACK TO SAVEPOINT op; RELEASE SAVEPOINT op",
                      "storage: rollback savepoint");
  }
  return s;
}

absl::Status PgWriter::Begin() {
  absl::Status txn = conn_->ok() ? absl::OkStatus() : conn_->Reconnect();
  if (txn.ok()) txn = conn_->Exec("BEGIN", "storage: begin write transaction");
  // A connection the database dropped while idle (a restart) is only seen at its next use; no
  // statement of the group has run yet, so one fresh try is safe.
  if (!txn.ok() && !conn_->ok() && conn_->Reconnect().ok()) {
    txn = conn_->Exec("BEGIN", "storage: begin write transaction");
  }
  return txn;
}

std::vector<absl::Status> PgWriter::RunTransaction(std::deque<Item>& items) {
  // A deadlock with another replica's writer (or a serialization failure) aborts one operation,
  // but the group's earlier operations still hold their locks: the whole group is rolled back
  // and run again after a short random pause, so that the other transaction can finish first.
  constexpr int kAttempts = 4;
  std::minstd_rand jitter(static_cast<unsigned>(absl::ToUnixNanos(absl::Now())));
  for (int attempt = 1;; ++attempt) {
    bool deadlocked = false;
    std::vector<absl::Status> results = RunOnce(items, attempt < kAttempts, &deadlocked);
    if (!deadlocked) return results;
    std::this_thread::sleep_for(std::chrono::milliseconds(5 + jitter() % 45));
  }
}

std::vector<absl::Status> PgWriter::RunOnce(std::deque<Item>& items, bool may_retry,
                                            bool* deadlocked) {
  std::vector<absl::Status> results(items.size());
  absl::Status txn = Begin();
  for (size_t i = 0; i < items.size() && txn.ok(); ++i) {
    absl::Status s = RunInSavepoint(items[i].op);
    if (absl::IsAborted(s) && conn_->ok() && may_retry) {
      *deadlocked = true;
      (void)conn_->Exec("ROLLBACK", "storage: rollback after a deadlock");
      return results;
    }
    if (!s.ok() && !conn_->ok()) txn = s;  // The connection is gone, and the transaction with it.
    results[i] = std::move(s);
  }
  bool at_commit = false;
  if (txn.ok()) {
    txn = conn_->Commit("storage: commit");
    at_commit = true;
  } else if (conn_->ok()) {
    (void)conn_->Exec("ROLLBACK", "storage: rollback");
  }
  if (!txn.ok()) {
    // A failed COMMIT says itself what became of the group (rolled back, or outcome unknown when
    // the connection went); any earlier failure means nothing of the group was kept.
    const absl::Status failed =
        at_commit ? txn
                  : absl::Status(txn.code(), absl::StrCat("storage: transaction not committed: ",
                                                          txn.message()));
    std::fill(results.begin(), results.end(), failed);
  }
  return results;
}

}  // namespace fmpc::internal
