// The PostgreSQL store's writer: one thread and one connection that commit every queued write
// (Ingest, the audit of moves) as one transaction, each operation inside its own SAVEPOINT so a
// failing one rolls back alone; `done` runs after COMMIT returned, so an OK `done` is durable.
// Schema changes (new sample partitions) run as items of their own, each in its own short
// transaction before the group's data, so the lock they take on the samples table is held for
// the DDL only.
//
// Thread-safety: Submit/Run from any thread; operations run on the writer thread only.
#ifndef FMPC_STORAGE_POSTGRES_INTERNAL_PG_WRITER_H_
#define FMPC_STORAGE_POSTGRES_INTERNAL_PG_WRITER_H_

#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <thread>

#include "absl/status/status.h"
#include "absl/time/time.h"
#include "storage/internal/group_queue.h"
#include "storage/postgres/internal/pg.h"

namespace fmpc::internal {

struct PgWriterOptions {
  QueueBounds queue{.max_queued_weight = 2'000'000};
  // Run on the writer thread every `chore_period` while the store is open (retention).
  std::function<void(PgConn&)> chore;
  absl::Duration chore_period = absl::Hours(1);
};

class PgWriter {
 public:
  using Op = std::function<absl::Status(PgConn&)>;
  using Done = std::function<void(absl::Status)>;
  enum class Kind { kData, kSchema };

  PgWriter(std::unique_ptr<PgConn> conn, PgWriterOptions options);
  // Stops accepting work, commits everything queued, joins.
  ~PgWriter();
  PgWriter(const PgWriter&) = delete;
  PgWriter& operator=(const PgWriter&) = delete;

  // Queues `op`; `done` runs once, after COMMIT, or inline with the refusal (UNAVAILABLE when
  // stopping, RESOURCE_EXHAUSTED when there is no room within `wait`), which is also returned.
  absl::Status Submit(Op op, int64_t weight, absl::Duration wait, Done done,
                      Kind kind = Kind::kData);
  // Submit with the enqueue timeout, then block until `done`.
  absl::Status Run(Op op, int64_t weight, Kind kind = Kind::kData);
  absl::Duration enqueue_timeout() const { return options_.queue.enqueue_timeout; }

 private:
  struct Item : WriteItem<Op> {
    Kind kind = Kind::kData;
  };
  void Loop();
  // Runs `op` inside a savepoint, rolled back to it when the op fails.
  absl::Status RunInSavepoint(const Op& op);
  // BEGIN, reconnecting first when the connection is known to be gone.
  absl::Status Begin();
  // Runs `items` in one transaction, each in a savepoint; their statuses (or the commit's). A
  // group that met a deadlock is run again, a few times at most.
  std::vector<absl::Status> RunTransaction(std::deque<Item>& items);
  // One attempt; sets `deadlocked` (and commits nothing) when an operation was aborted by a
  // deadlock or a serialization failure and `may_retry`.
  std::vector<absl::Status> RunOnce(std::deque<Item>& items, bool may_retry, bool* deadlocked);

  const PgWriterOptions options_;
  std::unique_ptr<PgConn> conn_;  // Writer thread only.
  GroupQueue<Item> queue_;
  std::thread thread_;
};

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_POSTGRES_INTERNAL_PG_WRITER_H_
