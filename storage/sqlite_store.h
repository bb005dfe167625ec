// SqliteStore: the one SQLite file behind the server — historian samples, models and versioned
// rule sets (start here; docs/STORAGE.md explains schema, durability and threading).
//
//   SqliteStoreOptions options;
//   options.path = "/var/lib/fmpc/fmpc.db";
//   FMPC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteStore> store, SqliteStore::Open(options));
//   FMPC_ASSIGN_OR_RETURN(IngestResult r, store->Ingest(std::move(batches)));  // durable on OK
//
// Ownership and threads: Open starts ONE writer thread that owns the only writing connection
// (WAL mode, BEGIN IMMEDIATE, group commit of everything queued into one transaction) and opens
// a pool of read-only connections for queries. Every public method is thread-safe. Writes block
// the caller until COMMIT has returned (IngestAsync calls back instead). Only one SqliteStore
// may have a file open at a time, in any process: Open takes an exclusive advisory lock on
// "<path>.lock" (released automatically when the process dies, even by kill -9).
//
// Reads of recent samples are answered from an in-memory tail of each tag's newest samples
// (SqliteStoreOptions::tail_points_per_tag) when it holds the whole answer, else from the file;
// both give the same answer, and an acknowledged sample is in both.
//
// Destruction closes the readers, then commits everything already queued (every pending `done`
// runs) and closes the writer: the writer is the last connection, so it alone runs the final
// checkpoint. No method may be called during or after destruction.
#ifndef FMPC_STORAGE_SQLITE_STORE_H_
#define FMPC_STORAGE_SQLITE_STORE_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "storage/store.h"

namespace fmpc {

namespace internal {
class Writer;
class ReaderPool;
class SampleTail;
}  // namespace internal

struct SqliteStoreOptions {
  // Database file; created (with its schema) when missing if create_if_missing.
  std::string path;
  bool create_if_missing = true;

  // PRAGMA synchronous in WAL mode. kFull (default) fsyncs the WAL at every commit, so an
  // acknowledged sample survives kill -9 AND power loss; kNormal survives kill -9 only (the WAL
  // write has reached the OS, the fsync waits for the next checkpoint). docs/STORAGE.md.
  enum class Synchronous { kFull, kNormal };
  Synchronous synchronous = Synchronous::kFull;

  // How long a connection waits for a lock held by someone else, ms, >= 0.
  int busy_timeout_ms = 5000;
  // Read-only connections for queries, in [1, 64].
  int reader_connections = 4;
  // Writer queue bound, samples (>= 1); blocking writes wait up to enqueue_timeout for room,
  // then fail RESOURCE_EXHAUSTED; IngestAsync fails at once.
  int64_t max_queued_samples = 2'000'000;
  absl::Duration enqueue_timeout = absl::Seconds(10);
  // Samples committed per transaction at most (>= 1; one operation always fits).
  int64_t max_group_samples = 1'000'000;
  // Checkpoint after a commit that leaves this many pages in the WAL (>= 0; 0 disables automatic
  // checkpoints; PRAGMA wal_autocheckpoint's meaning, run by the writer so failures are seen).
  int wal_autocheckpoint_pages = 4000;
  // Told when checkpoints fail and when they succeed again (internal::WriterOptions::
  // on_checkpoint: writer thread, rate-limited); may be empty.
  std::function<void(const absl::Status&, int64_t failures_in_a_row)> on_checkpoint;
  // Cap on the database file, bytes (>= 0; 0 = no cap). Writes beyond it fail with
  // RESOURCE_EXHAUSTED ("database or disk is full") exactly as a full disk would.
  int64_t max_database_bytes = 0;

  // The in-memory tail (storage/internal/sample_tail.h): the newest `tail_points_per_tag` samples
  // of each tag read so far, at most `tail_max_tags` tags, answer the latest-window reads without
  // a read of the file; an acknowledged sample is in it before the acknowledgement. Each point
  // costs about 24 bytes. 0 points turns the tail off. Both in [0, 1'000'000].
  int tail_points_per_tag = 512;
  int tail_max_tags = 4096;

  // INVALID_ARGUMENT naming the field, e.g. "reader_connections: must be in [1, 64], got 0".
  absl::Status Validate() const;
};

// Counters of the writer, for tests and diagnostics.
struct StoreStats {
  int64_t transactions = 0;  // Write transactions committed (one per group).
  int64_t operations = 0;    // Write operations run (Ingest calls, model/rule-set changes).
  int64_t failed_commits = 0;
  int64_t checkpoints = 0;
  int64_t failed_checkpoints = 0;  // A failed checkpoint loses nothing; the WAL keeps growing.
  int64_t writer_cpu_ns = 0;       // CPU time the writer thread spent in write transactions.
  int64_t tail_tags = 0;           // Tags whose newest samples are held in memory.
  int64_t tail_answers = 0;        // Queries answered from memory, without a read of the file.
};

class SqliteStore final : public Store {
 public:
  // Opens (creating if allowed), configures (WAL, synchronous, foreign keys), migrates and starts
  // the writer. Errors, each naming the path:
  //   INVALID_ARGUMENT   bad options;
  //   FAILED_PRECONDITION schema newer than this binary ("schema version 9 is newer than this
  //                      binary supports (2)"), not an fmpc file, or the file is already open
  //                      in another SqliteStore ("<path>.lock" held), or missing and
  //                      !create_if_missing;
  //   PERMISSION_DENIED  the file (or its directory, for the WAL) is read-only;
  //   UNAVAILABLE        another connection holds a lock longer than busy_timeout_ms;
  //   DATA_LOSS          not a database / corrupt.
  static absl::StatusOr<std::unique_ptr<SqliteStore>> Open(const SqliteStoreOptions& options);

  ~SqliteStore() override;
  SqliteStore(const SqliteStore&) = delete;
  SqliteStore& operator=(const SqliteStore&) = delete;

  // SampleStore.
  absl::StatusOr<IngestResult> Ingest(std::vector<SampleBatch> batches) override;
  void IngestAsync(std::vector<SampleBatch> batches,
                   std::function<void(absl::StatusOr<IngestResult>)> done) override;
  absl::StatusOr<std::vector<TagSeries>> Query(const SampleQuery& query) override;
  absl::StatusOr<std::vector<TagInfo>> ListTags(std::string_view prefix) override;
  absl::Status SetTagUnit(std::string_view tag, std::string_view unit) override;

  // MoveAudit.
  void AppendMoveAsync(std::string_view model, int64_t time_us, std::string record,
                       int64_t keep_per_model, std::function<void(absl::Status)> done) override;
  absl::StatusOr<std::vector<StoredMove>> ListMoves(std::string_view model, int64_t limit,
                                                    int64_t before_id) override;

  // RuleSetRepository.
  absl::StatusOr<ModelRecord> CreateModel(std::string_view name, std::string_view spec,
                                          const std::vector<TagUnit>& tags) override;
  absl::StatusOr<ModelRecord> GetModel(std::string_view name) override;
  absl::StatusOr<std::vector<ModelRecord>> ListModels() override;
  absl::StatusOr<int64_t> DeleteModel(std::string_view name) override;
  absl::StatusOr<RuleSetInfo> AddRuleSet(std::string_view model, const NewRuleSet& set,
                                         bool activate) override;
  absl::StatusOr<std::vector<RuleSetInfo>> ListRuleSets(std::string_view model) override;
  absl::StatusOr<RuleSet> GetRuleSet(std::string_view model, int64_t version) override;
  absl::StatusOr<Activation> ActivateRuleSet(std::string_view model, int64_t version) override;
  absl::StatusOr<Activation> RollbackRuleSet(std::string_view model) override;

  // RebuildLocks: in this process only, since no other process can open the file.
  absl::StatusOr<std::unique_ptr<RebuildLease>> TryLockRebuild(std::string_view model) override {
    return rebuild_locks_.TryLockRebuild(model);
  }

  // Online backup: copies one consistent snapshot of the database (everything committed when the
  // copy starts) to `dest_path`, which must not exist, using SQLite's backup API from a reader
  // connection — writes go on meanwhile. The copy opens as an ordinary store. Errors:
  // ALREADY_EXISTS if dest_path exists; the mapped SQLite error naming dest_path otherwise.
  absl::Status BackupTo(const std::string& dest_path);

  // Diagnostics: PRAGMA integrity_check's answer ("ok" when sound), on a reader connection.
  absl::StatusOr<std::string> IntegrityCheck();
  // PRAGMA user_version of the open file (== internal::kSchemaVersion after Open).
  absl::StatusOr<int64_t> SchemaVersion();
  StoreStats stats() const;
  const std::string& path() const { return path_; }

 private:
  SqliteStore(std::string path, int lock_fd, std::unique_ptr<internal::Writer> writer,
              std::unique_ptr<internal::ReaderPool> readers,
              std::unique_ptr<internal::SampleTail> tail);
  // The samples from the file, in one read transaction.
  absl::StatusOr<std::vector<TagSeries>> QueryFile(const SampleQuery& query);
  // Starts tracking each tag of `tags` (all known) that the tail does not hold yet.
  void LoadTail(const std::vector<std::string>& tags);

  std::string path_;
  int lock_fd_;  // Advisory lock on "<path>.lock"; closed last.
  // Declared before readers_ so that it is destroyed after them: the writer closes last.
  std::unique_ptr<internal::Writer> writer_;
  std::unique_ptr<internal::ReaderPool> readers_;
  std::unique_ptr<internal::SampleTail> tail_;  // Null when turned off.
  LocalRebuildLocks rebuild_locks_{"this server"};
};

}  // namespace fmpc

#endif  // FMPC_STORAGE_SQLITE_STORE_H_
