#include "storage/postgres/internal/pg_schema.h"

#include <array>
#include <string_view>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"

namespace fmpc::internal {
namespace {

// Step 1: everything SQLite's five steps hold, in PostgreSQL's types. samples is partitioned by
// time range (partitions are made on demand by the writer, dropped whole by retention); its key
// is the only index a query needs. A model's versions are numbered under its row lock
// (storage/postgres/pg_rule_sets.cc), so replicas never give one number twice.
constexpr std::string_view kStep1 = R"sql(
CREATE TABLE tags (
  id         bigserial PRIMARY KEY,
  name       text   NOT NULL UNIQUE,
  unit       text   NOT NULL DEFAULT '',
  created_us bigint NOT NULL
);
CREATE TABLE samples (
  tag_id  bigint           NOT NULL,
  ts_us   bigint           NOT NULL,
  value   double precision,
  quality smallint         NOT NULL CHECK (quality IN (0, 1, 2)),
  PRIMARY KEY (tag_id, ts_us)
) PARTITION BY RANGE (ts_us);
CREATE TABLE models (
  id             bigserial PRIMARY KEY,
  name           text   NOT NULL UNIQUE,
  spec           bytea  NOT NULL,
  created_us     bigint NOT NULL,
  updated_us     bigint NOT NULL,
  active_version bigint
);
CREATE TABLE rule_sets (
  model_id               bigint           NOT NULL REFERENCES models(id) ON DELETE CASCADE,
  version                bigint           NOT NULL,
  created_us             bigint           NOT NULL,
  mode                   integer          NOT NULL,
  from_us                bigint           NOT NULL,
  to_us                  bigint           NOT NULL,
  raw_rule_count         bigint           NOT NULL,
  incremental_rule_count bigint           NOT NULL,
  fractal_rule_count     bigint           NOT NULL,
  quiescent_rule_count   bigint           NOT NULL,
  fractal_dimension      double precision,
  r_memory_bytes         bigint           NOT NULL,
  s_memory_bytes         bigint           NOT NULL,
  build_seconds          double precision NOT NULL,
  samples_used           bigint           NOT NULL,
  segments               bigint           NOT NULL,
  r_blob                 bytea            NOT NULL,
  s_blob                 bytea            NOT NULL,
  arx_blob               bytea            NOT NULL,
  lmn_blob               bytea            NOT NULL,
  validation             bytea            NOT NULL,
  PRIMARY KEY (model_id, version)
);
CREATE TABLE rule_set_activations (
  model_id     bigint NOT NULL,
  seq          bigint NOT NULL,
  version      bigint NOT NULL,
  activated_us bigint NOT NULL,
  PRIMARY KEY (model_id, seq),
  FOREIGN KEY (model_id, version) REFERENCES rule_sets(model_id, version) ON DELETE CASCADE
);
CREATE TABLE moves (
  id       bigserial PRIMARY KEY,
  model_id bigint NOT NULL REFERENCES models(id) ON DELETE CASCADE,
  time_us  bigint NOT NULL,
  record   bytea  NOT NULL
);
CREATE INDEX moves_by_model ON moves(model_id, id);
)sql";

constexpr std::array<std::string_view, kPgSchemaVersion> kMigrations = {kStep1};

absl::StatusOr<int64_t> StoredPartitionUs(PgConn& conn) {
  FMPC_ASSIGN_OR_RETURN(PgResult r,
                        conn.Query("SELECT value FROM fmpc_meta WHERE key = 'partition_us'", {},
                                   "schema: read partition width"));
  if (r.rows() == 0) return absl::DataLossError("schema: fmpc_meta has no partition_us");
  int64_t us = 0;
  if (!absl::SimpleAtoi(r.Text(0, 0), &us) || us <= 0) {
    return absl::DataLossError("schema: fmpc_meta.partition_us is not a positive integer");
  }
  return us;
}

absl::Status ApplyStep(PgConn& conn, int64_t v, int64_t partition_us) {
  const std::string context = absl::StrCat("schema: migration to ", v);
  return InTransaction(conn, context, [&]() -> absl::Status {
    FMPC_RETURN_IF_ERROR(conn.Exec(kMigrations[static_cast<size_t>(v - 1)], context));
    if (v == 1) {
      FMPC_RETURN_IF_ERROR(
          conn.Query("INSERT INTO fmpc_meta(key, value) VALUES('partition_us', $1)",
                     {PgInt(partition_us)}, context)
              .status());
    }
    return conn
        .Query("UPDATE fmpc_meta SET value = $1 WHERE key = 'schema_version'", {PgInt(v)}, context)
        .status();
  });
}

}  // namespace

absl::StatusOr<int64_t> PgSchemaVersion(PgConn& conn) {
  FMPC_ASSIGN_OR_RETURN(PgResult r,
                        conn.Query("SELECT value FROM fmpc_meta WHERE key = 'schema_version'", {},
                                   "schema: read version"));
  int64_t v = 0;
  if (r.rows() == 0 || !absl::SimpleAtoi(r.Text(0, 0), &v)) {
    return absl::DataLossError("schema: fmpc_meta has no schema_version");
  }
  return v;
}

absl::StatusOr<int64_t> MigratePgSchema(PgConn& conn, int64_t partition_us) {
  // A session lock: held across the steps' own transactions, released below (or with the
  // connection, if this process dies midway).
  FMPC_RETURN_IF_ERROR(conn.Query("SELECT pg_advisory_lock($1, $2)",
                                  {PgInt(kPgLockSpace), PgInt(kPgMigrationLock)},
                                  "schema: lock for migration")
                           .status());
  absl::StatusOr<int64_t> width = [&]() -> absl::StatusOr<int64_t> {
    FMPC_RETURN_IF_ERROR(conn.Exec(
        "CREATE TABLE IF NOT EXISTS fmpc_meta (key text PRIMARY KEY, value text NOT NULL);"
        "INSERT INTO fmpc_meta(key, value) VALUES('schema_version', '0') ON CONFLICT DO NOTHING",
        "schema: create fmpc_meta"));
    FMPC_ASSIGN_OR_RETURN(const int64_t current, PgSchemaVersion(conn));
    if (current > kPgSchemaVersion) {
      return absl::FailedPreconditionError(absl::StrCat(
          "schema version ", current, " is newer than this binary supports (", kPgSchemaVersion,
          "); use the fmpc-server release that wrote it, or a newer one"));
    }
    for (int64_t v = current + 1; v <= kPgSchemaVersion; ++v) {
      FMPC_RETURN_IF_ERROR(ApplyStep(conn, v, partition_us));
    }
    return StoredPartitionUs(conn);
  }();
  (void)conn.Query("SELECT pg_advisory_unlock($1, $2)",
                   {PgInt(kPgLockSpace), PgInt(kPgMigrationLock)}, "schema: unlock");
  return width;
}

}  // namespace fmpc::internal
