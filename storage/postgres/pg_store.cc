// PgStore: opening, the historian half, retention and the rebuild locks. Models, rule sets and
// the audit of moves are in pg_rule_sets.cc.
#include "storage/postgres/pg_store.h"

#include <algorithm>
#include <limits>
#include <map>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "storage/internal/group_queue.h"
#include "storage/postgres/internal/pg.h"
#include "storage/postgres/internal/pg_pool.h"
#include "storage/postgres/internal/pg_samples.h"
#include "storage/postgres/internal/pg_schema.h"
#include "storage/postgres/internal/pg_writer.h"

namespace fmpc {

using internal::PgConn;
using internal::PgInt;
using internal::PgParam;
using internal::PgResult;
using internal::PgText;
using internal::PgWriter;

absl::Status PgStoreOptions::Validate() const {
  if (url.empty()) return absl::InvalidArgumentError("url: must not be empty");
  FMPC_RETURN_IF_ERROR(ValidateReplicaName(replica_name));
  if (connections < 1 || connections > 64) {
    return absl::InvalidArgumentError(
        absl::StrCat("connections: must be in [1, 64], got ", connections));
  }
  if (absl::Status s =
          internal::ValidateQueueBounds(max_queued_samples, max_group_samples, enqueue_timeout);
      !s.ok()) {
    return s;
  }
  if (partition_days < 1 || partition_days > 3660) {
    return absl::InvalidArgumentError(
        absl::StrCat("partition_days: must be in [1, 3660], got ", partition_days));
  }
  if (retention_days < 0 || retention_days > kMaxRetentionDays) {
    return absl::InvalidArgumentError(absl::StrCat("retention_days: must be in [0, ",
                                                   kMaxRetentionDays, "], got ", retention_days));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<PgStore>> PgStore::Open(const PgStoreOptions& options) {
  FMPC_RETURN_IF_ERROR(options.Validate());
  internal::PgConnectInfo info{options.url, options.replica_name, options.connect_timeout};
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PgConn> writer_conn, info.Connect());
  constexpr int64_t kDayUs = 86'400'000'000;
  FMPC_ASSIGN_OR_RETURN(const int64_t partition_us,
                        internal::MigratePgSchema(*writer_conn, options.partition_days * kDayUs));
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<internal::PgPool> pool,
                        internal::PgPool::Create(info, options.connections));
  auto samples = std::make_unique<internal::PgSamples>(partition_us);
  internal::PgWriterOptions wo;
  wo.queue = {options.max_queued_samples, options.max_group_samples, options.enqueue_timeout};
  if (options.retention_days > 0) {
    wo.chore = [s = samples.get(), days = options.retention_days](PgConn& conn) {
      (void)internal::InTransaction(conn, "retention",
                                    [&] { return s->DropExpired(conn, days).status(); });
    };
  }
  auto writer = std::make_unique<PgWriter>(std::move(writer_conn), std::move(wo));
  return std::unique_ptr<PgStore>(
      new PgStore(options, std::move(pool), std::move(samples), std::move(writer)));
}

PgStore::PgStore(PgStoreOptions options, std::unique_ptr<internal::PgPool> pool,
                 std::unique_ptr<internal::PgSamples> samples,
                 std::unique_ptr<internal::PgWriter> writer)
    : options_(std::move(options)),
      pool_(std::move(pool)),
      samples_(std::move(samples)),
      writer_(std::move(writer)) {}

// The writer goes first: it commits what is queued, and its operations use samples_.
PgStore::~PgStore() { writer_.reset(); }

absl::StatusOr<int64_t> PgStore::SchemaVersion() {
  return internal::WithConnection(*pool_,
                                  [](PgConn& conn) { return internal::PgSchemaVersion(conn); });
}

absl::StatusOr<int64_t> PgStore::ApplyRetention() {
  if (options_.retention_days == 0) return 0;
  int64_t dropped = 0;
  FMPC_RETURN_IF_ERROR(writer_->Run(
      [this, &dropped](PgConn& conn) -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(dropped, samples_->DropExpired(conn, options_.retention_days));
        return absl::OkStatus();
      },
      1, PgWriter::Kind::kSchema));
  return dropped;
}

// ---------------------------------------------------------------------------------------------
// Ingest

void PgStore::SubmitIngest(std::vector<SampleBatch> batches, absl::Duration wait,
                           std::function<void(absl::StatusOr<IngestResult>)> done) {
  auto pending = std::make_shared<internal::PendingIngest>(std::move(batches));
  if (pending->valid_samples == 0) {
    done(pending->prepared);  // Nothing to write: no need to wait for a commit.
    return;
  }
  internal::PgSamples* samples = samples_.get();
  std::vector<int64_t> missing = samples->MissingPartitions(*pending);
  if (!missing.empty()) {
    // Refused at the door (queue full, shutting down): the ingest is refused with it, since its
    // rows would have no partition to go into.
    const absl::Status queued = writer_->Submit(
        [samples, missing](PgConn& conn) { return samples->CreatePartitions(conn, missing); }, 1,
        wait,
        [samples, missing](const absl::Status& s) {
          if (s.ok()) samples->MarkPartitions(missing);
        },
        PgWriter::Kind::kSchema);
    if (!queued.ok()) {
      done(queued);
      return;
    }
  }
  // A refusal reaches `done` too.
  (void)writer_->Submit([samples, pending](PgConn& conn) { return samples->Apply(conn, *pending); },
                        pending->valid_samples, wait,
                        [samples, pending, done = std::move(done)](absl::Status s) {
                          if (!s.ok()) {
                            done(std::move(s));
                            return;
                          }
                          samples->Committed(*pending);
                          done(std::move(pending->result));
                        });
}

void PgStore::IngestAsync(std::vector<SampleBatch> batches,
                          std::function<void(absl::StatusOr<IngestResult>)> done) {
  SubmitIngest(std::move(batches), absl::ZeroDuration(), std::move(done));
}

absl::StatusOr<IngestResult> PgStore::Ingest(std::vector<SampleBatch> batches) {
  return AwaitIngest([&](std::function<void(absl::StatusOr<IngestResult>)> done) {
    SubmitIngest(std::move(batches), writer_->enqueue_timeout(), std::move(done));
  });
}

absl::Status PgStore::SetTagUnit(std::string_view tag, std::string_view unit) {
  FMPC_RETURN_IF_ERROR(ValidateTag(tag));
  return internal::WithConnection(*pool_, [&](PgConn& conn) {
    return internal::UpsertTagUnit(conn, tag, unit, absl::ToUnixMicros(absl::Now()));
  });
}

// ---------------------------------------------------------------------------------------------
// Reads

absl::StatusOr<std::vector<TagSeries>> PgStore::Query(const SampleQuery& query) {
  FMPC_RETURN_IF_ERROR(ValidateQuery(query));
  return internal::WithConnection(*pool_,
                                  [&](PgConn& conn) { return samples_->Read(conn, query); });
}

absl::StatusOr<std::vector<TagInfo>> PgStore::ListTags(std::string_view prefix) {
  return internal::WithConnection(
      *pool_, [&](PgConn& conn) -> absl::StatusOr<std::vector<TagInfo>> {
        FMPC_ASSIGN_OR_RETURN(
            PgResult r,
            conn.Query("SELECT name, unit, created_us,"
                       " coalesce((SELECT min(ts_us) FROM samples WHERE tag_id = tags.id), 0),"
                       " coalesce((SELECT max(ts_us) FROM samples WHERE tag_id = tags.id), 0)"
                       " FROM tags WHERE starts_with(name, $1) ORDER BY name COLLATE \"C\"",
                       {PgText(prefix)}, "tags: list"));
        std::vector<TagInfo> out;
        out.reserve(static_cast<size_t>(r.rows()));
        for (int row = 0; row < r.rows(); ++row) {
          out.push_back(
              TagInfo{r.Text(row, 0), r.Text(row, 1), r.Int(row, 2), r.Int(row, 3), r.Int(row, 4)});
        }
        return out;
      });
}

// ---------------------------------------------------------------------------------------------
// Rebuild locks

namespace {

// Holds its own connection, so the session lock lives exactly as long as the lease (or the
// process: the server ends the session when the connection drops).
class PgRebuildLease final : public RebuildLease {
 public:
  PgRebuildLease(std::unique_ptr<PgConn> conn, std::vector<PgParam> key, std::string model)
      : conn_(std::move(conn)), key_(std::move(key)), model_(std::move(model)) {}

  absl::Status StillHeld() override {
    absl::StatusOr<PgResult> held = conn_->Query(
        "SELECT 1 FROM pg_locks WHERE pid = pg_backend_pid() AND locktype = 'advisory' AND"
        " granted AND classid = $1::bigint::oid AND objid = $2::bigint::oid AND objsubid = 2",
        key_, "rebuild lock: check");
    if (held.ok() && held->rows() == 1) return absl::OkStatus();
    return absl::FailedPreconditionError(
        absl::StrCat("model '", model_,
                     "': the rebuild lost its lock (the database connection holding it ended); "
                     "nothing was stored, rebuild again"));
  }

 private:
  std::unique_ptr<PgConn> conn_;
  std::vector<PgParam> key_;
  std::string model_;
};

class NoModelLease final : public RebuildLease {};

}  // namespace

absl::StatusOr<std::unique_ptr<RebuildLease>> PgStore::TryLockRebuild(std::string_view model) {
  FMPC_ASSIGN_OR_RETURN(PgResult id, internal::WithConnection(*pool_, [&](PgConn& conn) {
                          return conn.Query("SELECT id FROM models WHERE name = $1",
                                            {PgText(model)}, "rebuild lock: find model");
                        }));
  // No such model: nothing to protect, and the rebuild itself answers NOT_FOUND.
  if (id.rows() == 0) return std::make_unique<NoModelLease>();
  const std::vector<PgParam> key = {PgInt(internal::kPgRebuildLockSpace), PgInt(id.Int(0, 0))};
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PgConn> conn, pool_->info().Connect());
  FMPC_ASSIGN_OR_RETURN(PgResult got, conn->Query("SELECT pg_try_advisory_lock($1, $2::integer)",
                                                  key, "rebuild lock: take"));
  if (got.Text(0, 0) == "t") {
    return std::make_unique<PgRebuildLease>(std::move(conn), key, std::string(model));
  }
  FMPC_ASSIGN_OR_RETURN(
      PgResult holder,
      conn->Query("SELECT a.application_name FROM pg_locks l JOIN pg_stat_activity a"
                  " ON a.pid = l.pid WHERE l.locktype = 'advisory' AND l.granted AND l.database ="
                  " (SELECT oid FROM pg_database WHERE datname = current_database())"
                  " AND l.classid = $1::bigint::oid AND l.objid = $2::bigint::oid"
                  " AND l.objsubid = 2",
                  key, "rebuild lock: find holder"));
  return RebuildHeldError(model, holder.rows() > 0 ? holder.Text(0, 0) : "another replica");
}

}  // namespace fmpc
