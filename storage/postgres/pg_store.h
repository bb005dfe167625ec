// PgStore: the Store on PostgreSQL, for a site that outgrows one file on one machine — several
// fmpc-server replicas on one database, years of history, hundreds of loops
// (docs/STORAGE.md, "PostgreSQL").
//
//   PgStoreOptions options;
//   options.url = "postgresql://fmpc@db1:5432/fmpc";
//   options.replica_name = "fmpc-a";
//   FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PgStore> store, PgStore::Open(options));
//
// Same contract as SqliteStore (storage/store.h): an Ingest is answered only after COMMIT, so a
// finished Ingest is read by every replica. Writes (Ingest, IngestAsync, AppendMoveAsync) go to
// one writer thread that commits everything queued as one transaction (group commit); reads and
// model changes use a pool of connections, each with its statements prepared once. Samples are
// range-partitioned by time (partition_days wide); retention_days > 0 drops whole partitions that
// ended longer ago than that. Rebuild locks are PostgreSQL session advisory locks: they end with
// the connection, so a replica killed mid-rebuild frees its model.
//
// A connection broken by a database restart is re-opened at its next use; the call that met the
// broken connection fails UNAVAILABLE and lost nothing that was acknowledged.
#ifndef FMPC_STORAGE_POSTGRES_PG_STORE_H_
#define FMPC_STORAGE_POSTGRES_PG_STORE_H_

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
class PgPool;
class PgSamples;
class PgWriter;
}  // namespace internal

// A hundred years: the longest retention (a longer one would overflow the cutoff's µs).
inline constexpr int kMaxRetentionDays = 36'600;

struct PgStoreOptions {
  // libpq connection string or URI ("postgresql://user:password@host:port/database?...").
  std::string url;
  // This server's name among the replicas (the connections' application_name): a refused rebuild
  // names the replica that holds the model. 1..63 bytes of [A-Za-z0-9_.:-].
  std::string replica_name = "fmpc-server";
  // Pooled connections for reads and model changes, in [1, 64]; the writer has its own and each
  // running rebuild holds one more for its lock.
  int connections = 4;
  // Writer queue bound, samples (>= 1): blocking writes wait up to enqueue_timeout for room,
  // then fail RESOURCE_EXHAUSTED; IngestAsync fails at once.
  int64_t max_queued_samples = 2'000'000;
  absl::Duration enqueue_timeout = absl::Seconds(10);
  // Samples committed per transaction at most (>= 1; one operation always fits).
  int64_t max_group_samples = 1'000'000;
  // Width of one sample partition, days, in [1, 3660].
  int partition_days = 30;
  // Partitions whose whole range is older than this many days (by the server clock) are
  // dropped, at Open and then hourly; 0 keeps every sample. At most kMaxRetentionDays.
  int retention_days = 0;
  // How long Open waits for the database, and each connection attempt.
  absl::Duration connect_timeout = absl::Seconds(10);

  // INVALID_ARGUMENT naming the field, e.g. "connections: must be in [1, 64], got 0".
  absl::Status Validate() const;
};

class PgStore final : public Store {
 public:
  // Connects, migrates the schema (under an advisory lock, so replicas starting together migrate
  // once) and starts the writer. Errors: INVALID_ARGUMENT bad options; UNAVAILABLE the database
  // cannot be reached (the message names host and port, never the password);
  // FAILED_PRECONDITION schema newer than this binary.
  static absl::StatusOr<std::unique_ptr<PgStore>> Open(const PgStoreOptions& options);

  ~PgStore() override;
  PgStore(const PgStore&) = delete;
  PgStore& operator=(const PgStore&) = delete;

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

  // RebuildLocks, across every replica on the database.
  absl::StatusOr<std::unique_ptr<RebuildLease>> TryLockRebuild(std::string_view model) override;

  // The schema version of the database (== the newest this binary knows after Open).
  absl::StatusOr<int64_t> SchemaVersion();
  // Drops the partitions older than retention_days now (Open and the writer do it on their own);
  // returns how many it dropped.
  absl::StatusOr<int64_t> ApplyRetention();

 private:
  PgStore(PgStoreOptions options, std::unique_ptr<internal::PgPool> pool,
          std::unique_ptr<internal::PgSamples> samples, std::unique_ptr<internal::PgWriter> writer);
  // Queues the ingest (after the partitions it needs); `done` runs after COMMIT.
  void SubmitIngest(std::vector<SampleBatch> batches, absl::Duration wait,
                    std::function<void(absl::StatusOr<IngestResult>)> done);

  PgStoreOptions options_;
  std::unique_ptr<internal::PgPool> pool_;
  std::unique_ptr<internal::PgSamples> samples_;
  std::unique_ptr<internal::PgWriter> writer_;
};

}  // namespace fmpc

#endif  // FMPC_STORAGE_POSTGRES_PG_STORE_H_
