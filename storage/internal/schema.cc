#include "storage/internal/schema.h"

#include <array>
#include <string_view>

#include "absl/strings/str_cat.h"

namespace fmpc::internal {
namespace {

// Step 1: the historian. samples is WITHOUT ROWID keyed (tag_id, ts_us): the key is the only
// index a query needs, and the table is the index (no second B-tree to update per insert).
// No foreign key from samples to tags: tags are never deleted, and the check would cost an
// extra lookup per inserted sample.
constexpr std::string_view kStep1 = R"sql(
CREATE TABLE tags (
  id         INTEGER PRIMARY KEY,
  name       TEXT    NOT NULL UNIQUE,
  unit       TEXT    NOT NULL DEFAULT '',
  created_us INTEGER NOT NULL
);
CREATE TABLE samples (
  tag_id  INTEGER NOT NULL,
  ts_us   INTEGER NOT NULL,
  value   REAL,
  quality INTEGER NOT NULL CHECK (quality IN (0, 1, 2)),
  PRIMARY KEY (tag_id, ts_us)
) WITHOUT ROWID;
)sql";

// Step 2: models, versioned rule sets, and the activation history behind the active pointer.
constexpr std::string_view kStep2 = R"sql(
CREATE TABLE models (
  id             INTEGER PRIMARY KEY,
  name           TEXT    NOT NULL UNIQUE,
  spec           BLOB    NOT NULL,
  created_us     INTEGER NOT NULL,
  updated_us     INTEGER NOT NULL,
  active_version INTEGER
);
CREATE TABLE rule_sets (
  model_id               INTEGER NOT NULL REFERENCES models(id) ON DELETE CASCADE,
  version                INTEGER NOT NULL,
  created_us             INTEGER NOT NULL,
  mode                   INTEGER NOT NULL,
  from_us                INTEGER NOT NULL,
  to_us                  INTEGER NOT NULL,
  raw_rule_count         INTEGER NOT NULL,
  incremental_rule_count INTEGER NOT NULL,
  fractal_rule_count     INTEGER NOT NULL,
  quiescent_rule_count   INTEGER NOT NULL,
  fractal_dimension      REAL,
  r_memory_bytes         INTEGER NOT NULL,
  s_memory_bytes         INTEGER NOT NULL,
  build_seconds          REAL    NOT NULL,
  samples_used           INTEGER NOT NULL,
  segments               INTEGER NOT NULL,
  r_blob                 BLOB    NOT NULL,
  s_blob                 BLOB    NOT NULL,
  PRIMARY KEY (model_id, version)
);
CREATE TABLE rule_set_activations (
  model_id     INTEGER NOT NULL,
  seq          INTEGER NOT NULL,
  version      INTEGER NOT NULL,
  activated_us INTEGER NOT NULL,
  PRIMARY KEY (model_id, seq),
  FOREIGN KEY (model_id, version) REFERENCES rule_sets(model_id, version) ON DELETE CASCADE
) WITHOUT ROWID;
)sql";

// Step 3: what a rebuild stores beside R and S: the encoded ARX baseline and the validation
// report (opaque bytes to storage, like the spec). Versions stored before it have neither.
constexpr std::string_view kStep3 = R"sql(
ALTER TABLE rule_sets ADD COLUMN arx_blob   BLOB NOT NULL DEFAULT x'';
ALTER TABLE rule_sets ADD COLUMN validation BLOB NOT NULL DEFAULT x'';
)sql";

// Step 4: the encoded local model network, the default predictor. Versions stored before it
// have none and serve the other variants.
constexpr std::string_view kStep4 = R"sql(
ALTER TABLE rule_sets ADD COLUMN lmn_blob BLOB NOT NULL DEFAULT x'';
)sql";

// Step 5: the audit trail of control moves (storage/move_audit.h); the record is opaque bytes.
constexpr std::string_view kStep5 = R"sql(
CREATE TABLE moves (
  id       INTEGER PRIMARY KEY,
  model_id INTEGER NOT NULL REFERENCES models(id) ON DELETE CASCADE,
  time_us  INTEGER NOT NULL,
  record   BLOB    NOT NULL
);
CREATE INDEX moves_by_model ON moves(model_id, id);
)sql";

constexpr std::array<std::string_view, kSchemaVersion> kMigrations = {kStep1, kStep2, kStep3,
                                                                      kStep4, kStep5};

absl::Status CheckApplicationId(SqliteDb& db) {
  absl::StatusOr<int64_t> app_id = db.QueryInt64("PRAGMA application_id");
  if (!app_id.ok()) return app_id.status();
  if (*app_id != 0 && *app_id != kApplicationId) {
    return absl::FailedPreconditionError(
        absl::StrCat("database '", db.path(), "': application_id ", *app_id,
                     " is not an fmpc database (expected ", kApplicationId, ")"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status MigrateSchema(SqliteDb& db, int target_version) {
  if (absl::Status s = CheckApplicationId(db); !s.ok()) return s;
  absl::StatusOr<int64_t> current = db.QueryInt64("PRAGMA user_version");
  if (!current.ok()) return current.status();
  if (*current > kSchemaVersion) {
    return absl::FailedPreconditionError(
        absl::StrCat("database '", db.path(), "': schema version ", *current,
                     " is newer than this binary supports (", kSchemaVersion,
                     "); use the fmpc-server release that wrote it, or a newer one"));
  }
  for (int64_t v = *current + 1; v <= target_version; ++v) {
    const std::string context = absl::StrCat("database '", db.path(), "': migration to ", v);
    if (absl::Status s = db.Exec("BEGIN IMMEDIATE", context); !s.ok()) return s;
    // PRAGMA values cannot be bound parameters; v and kApplicationId are our own integers.
    absl::Status s = db.Exec(kMigrations[static_cast<size_t>(v - 1)], context);
    if (s.ok()) {
      s = db.Exec(absl::StrCat("PRAGMA user_version = ", v,
                               "; PRAGMA application_id = ", kApplicationId, ";"),
                  context);
    }
    if (s.ok()) s = db.Exec("COMMIT", context);
    if (!s.ok()) {
      (void)db.Exec("ROLLBACK", context);
      return s;
    }
  }
  return absl::OkStatus();
}

}  // namespace fmpc::internal
