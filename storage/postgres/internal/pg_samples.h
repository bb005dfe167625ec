// The historian half of PgStore: how a validated ingest becomes rows (one multi-row statement per
// batch, arrays bound as parameters), the time partitions the rows go into, and the reads.
//
// Thread-safety: PgSamples' caches are locked; Apply, CreatePartitions and DropExpired run on
// the writer thread with its connection.
#ifndef FMPC_STORAGE_POSTGRES_INTERNAL_PG_SAMPLES_H_
#define FMPC_STORAGE_POSTGRES_INTERNAL_PG_SAMPLES_H_

#include <cstdint>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "storage/postgres/internal/pg.h"
#include "storage/sample_store.h"

namespace fmpc::internal {

// One Ingest call on its way to the writer: validated (PrepareBatches) and sorted.
struct PendingIngest {
  explicit PendingIngest(std::vector<SampleBatch> input);
  std::vector<SampleBatch> batches;
  IngestResult prepared;  // The validation's counts; Apply starts from these.
  IngestResult result;    // The counts once applied.
  int64_t valid_samples = 0;
  // Tag ids Apply looked up or created, remembered once the transaction committed.
  std::vector<std::pair<std::string, int64_t>> tag_ids;
};

class PgSamples {
 public:
  explicit PgSamples(int64_t partition_us) : partition_us_(partition_us) {}

  // The partitions (by index: [i·width, (i+1)·width) µs) the ingest needs and this process has
  // not seen created.
  std::vector<int64_t> MissingPartitions(const PendingIngest& ingest) const;
  // In the writer's transaction: creates them if no one has (under an advisory lock).
  absl::Status CreatePartitions(PgConn& conn, const std::vector<int64_t>& partitions);
  void MarkPartitions(const std::vector<int64_t>& partitions);

  // In the writer's transaction: stores the ingest, counting accepted / replaced / kept-first
  // exactly as SqliteStore does.
  absl::Status Apply(PgConn& conn, PendingIngest& ingest);
  // After COMMIT: remembers the tag ids the ingest used.
  void Committed(const PendingIngest& ingest);

  // The samples of every tag of a (validated) query, in one statement. NOT_FOUND
  // "tags[i]: unknown tag 'x'".
  absl::StatusOr<std::vector<TagSeries>> Read(PgConn& conn, const SampleQuery& query);

  // Drops the partitions whose whole range ended more than `retention_days` ago; the caller
  // runs it in a transaction. Returns how many went.
  absl::StatusOr<int64_t> DropExpired(PgConn& conn, int retention_days);

 private:
  absl::StatusOr<std::vector<int64_t>> TagIds(PgConn& conn, PendingIngest& ingest,
                                              const SampleBatch& batch);
  // The ids of `tags`, from memory when known, else from the table.
  absl::StatusOr<std::vector<int64_t>> KnownTagIds(PgConn& conn,
                                                   const std::vector<std::string>& tags);
  absl::Status ApplyBatch(PgConn& conn, const SampleBatch& batch,
                          const std::vector<int64_t>& tag_ids, IngestResult& result);

  const int64_t partition_us_;
  mutable absl::Mutex mu_;
  std::set<int64_t> partitions_ ABSL_GUARDED_BY(mu_);
  absl::flat_hash_map<std::string, int64_t> tag_ids_ ABSL_GUARDED_BY(mu_);
};

// Sets the unit of `tag` (creating it if new); an empty unit leaves the stored one.
absl::Status UpsertTagUnit(PgConn& conn, std::string_view tag, std::string_view unit,
                           int64_t now_us);

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_POSTGRES_INTERNAL_PG_SAMPLES_H_
