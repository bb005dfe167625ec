// The single writing connection and the thread that owns it (docs/DESIGN.md §8: exactly one
// writer, so SQLite 3.40 never sees two connections writing or checkpointing).
//
// Callers submit operations; the writer thread takes every operation queued (up to a group
// limit), runs them in ONE transaction (BEGIN IMMEDIATE … COMMIT: group commit, one fsync for
// the group with synchronous=FULL), each inside its own SAVEPOINT so that a failing operation
// rolls back alone, and only after COMMIT returns calls each operation's `done` with its status
// (the COMMIT error if the commit failed). So an OK `done` means "durable".
//
// The queue is bounded by weight (samples): Submit either waits for space up to a timeout or
// fails with RESOURCE_EXHAUSTED. An operation heavier than the bound is admitted when the queue
// is empty, so nothing is refused for its size alone.
//
// Thread-safety: Submit/Run from any thread. Operations run on the writer thread only and get
// the WriteContext (connection, cached statements, tag-id cache) that only that thread touches.
#ifndef FMPC_STORAGE_INTERNAL_WRITER_H_
#define FMPC_STORAGE_INTERNAL_WRITER_H_

#include <cstdint>
#include <deque>
#include <functional>
#include <initializer_list>
#include <string>
#include <string_view>
#include <thread>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/container/node_hash_map.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "storage/internal/group_queue.h"
#include "storage/internal/sqlite.h"

namespace fmpc::internal {

// What an operation sees on the writer thread. Statements are prepared once per SQL text and
// kept for the life of the connection; every use must reset them (ScopedReset).
class WriteContext {
 public:
  explicit WriteContext(SqliteDb db) : db_(std::move(db)) {}

  SqliteDb& db() { return db_; }
  absl::StatusOr<SqliteStmt*> Stmt(std::string_view sql);
  // Runs `sql` (a cached statement, as Stmt) to completion with `params` bound to ?1, ?2, …:
  // the writes whose parameters are all integers.
  absl::Status RunWithInts(std::string_view sql, std::initializer_list<int64_t> params);

  // Id of `tag`, inserting the tag row (created_us = now) if it is new. Cached.
  absl::StatusOr<int64_t> TagId(std::string_view tag, int64_t now_us);
  // Sets the unit of `tag` (creating the tag if new); an empty unit leaves the stored one.
  absl::Status SetTagUnit(std::string_view tag, std::string_view unit, int64_t now_us);
  // Forgets cached tag ids (called after any rollback, which may have undone an insert).
  void ForgetTagIds() { tag_ids_.clear(); }
  // Statements must go before the connection closes.
  void FinalizeStatements() { stmts_.clear(); }

 private:
  SqliteDb db_;
  // Node map: the pointers Stmt() returns stay valid when more statements are added.
  absl::node_hash_map<std::string, SqliteStmt> stmts_;
  absl::flat_hash_map<std::string, int64_t> tag_ids_;
};

struct WriterOptions {
  QueueBounds queue;
  // After a commit that leaves at least this many frames in the WAL, checkpoint it (PASSIVE) into
  // the database file; 0: never. This replaces SQLite's automatic checkpoint, whose failures are
  // silent, so that a checkpoint that cannot write (disk full, I/O error) is seen.
  int checkpoint_pages = 0;
  // Called on the writer thread when a checkpoint fails — the commit that triggered it stands,
  // the WAL grows until one succeeds — at the 1st, 10th, 100th, … failure in a row (a full disk
  // does not flood the log), and once with OK when one succeeds after failures. The count is the
  // failures in a row so far.
  std::function<void(const absl::Status&, int64_t failures_in_a_row)> on_checkpoint;
};

// Counters for tests and diagnostics.
struct WriterStats {
  int64_t transactions = 0;  // Groups committed.
  int64_t operations = 0;    // Operations run (committed or not).
  int64_t failed_commits = 0;
  int64_t checkpoints = 0;  // Checkpoints run (PASSIVE; busy readers may leave frames behind).
  int64_t failed_checkpoints = 0;
  int64_t cpu_ns = 0;  // CPU time of the writer thread inside transactions (capacity planning).
};

class Writer {
 public:
  using Op = std::function<absl::Status(WriteContext&)>;
  using Done = std::function<void(absl::Status)>;

  // Takes the (migrated, configured) connection and starts the thread.
  Writer(SqliteDb db, WriterOptions options);
  // Stops accepting work, commits everything queued, joins, closes the connection.
  ~Writer();
  Writer(const Writer&) = delete;
  Writer& operator=(const Writer&) = delete;

  // Queues `op`. `done` runs exactly once on the writer thread after the group's COMMIT, or
  // inline (with the error) if the op is refused: UNAVAILABLE after shutdown began,
  // RESOURCE_EXHAUSTED when there is no room within `wait` (zero = do not wait).
  void Submit(Op op, int64_t weight, absl::Duration wait, Done done);
  // Submit with the configured enqueue timeout, then block until `done`.
  absl::Status Run(Op op, int64_t weight);

  WriterStats stats() const;
  absl::Duration enqueue_timeout() const { return options_.queue.enqueue_timeout; }

 private:
  using Item = WriteItem<Op>;
  void Loop();
  void RunGroup(std::deque<Item>& group);
  static int WalHook(void* writer, sqlite3* db, const char* schema, int frames);
  void Checkpoint(sqlite3* db, const char* schema);

  const WriterOptions options_;
  WriteContext ctx_;  // Writer thread only (and the destructor after join).
  GroupQueue<Item> queue_;

  mutable absl::Mutex mu_;
  WriterStats stats_ ABSL_GUARDED_BY(mu_);
  int64_t checkpoint_failures_in_a_row_ = 0;  // Writer thread only.
  std::thread thread_;
};

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_INTERNAL_WRITER_H_
