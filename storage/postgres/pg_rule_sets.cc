// PgStore: models, rule-set versions, the activation history and the audit of moves. Each change
// is one transaction on a pooled connection; the model's row is locked first (SELECT … FOR
// UPDATE), so replicas changing one model at once take turns and never reuse a version.
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "storage/internal/model_lookup.h"
#include "storage/internal/sqlite.h"
#include "storage/postgres/internal/pg.h"
#include "storage/postgres/internal/pg_pool.h"
#include "storage/postgres/internal/pg_samples.h"
#include "storage/postgres/internal/pg_writer.h"
#include "storage/postgres/pg_store.h"

namespace fmpc {

using internal::InSnapshot;
using internal::InTransaction;
using internal::NoSuchModel;
using internal::PgBytes;
using internal::PgConn;
using internal::PgFloat;
using internal::PgInt;
using internal::PgParam;
using internal::PgResult;
using internal::PgText;
using internal::WithConnection;

namespace {

int64_t NowUs() { return absl::ToUnixMicros(absl::Now()); }

struct ModelRow {
  int64_t id = 0;
  int64_t active_version = 0;
};

enum class RowLock { kChange, kDelete };

// The model's id and active version, its row locked until the transaction ends. A change takes
// the lock that leaves the row's key alone (FOR NO KEY UPDATE), so that it does not wait for, or
// hold up, the key-share locks the moves' and rule sets' foreign keys take; a delete takes it all.
absl::StatusOr<ModelRow> LockModel(PgConn& conn, std::string_view name,
                                   RowLock lock = RowLock::kChange) {
  FMPC_ASSIGN_OR_RETURN(
      PgResult r,
      conn.Query(lock == RowLock::kDelete
                     ? "SELECT id, coalesce(active_version, 0) FROM models WHERE name = $1 FOR "
                       "UPDATE"
                     : "SELECT id, coalesce(active_version, 0) FROM models WHERE name = $1 FOR "
                       "NO KEY UPDATE",
                 {PgText(name)}, "models: lock"));
  if (r.rows() == 0) return NoSuchModel(name);
  return ModelRow{r.Int(0, 0), r.Int(0, 1)};
}

constexpr std::string_view kModelColumns =
    "SELECT name, spec, created_us, updated_us, coalesce(active_version, 0) FROM models";

ModelRecord ModelAt(const PgResult& r, int row) {
  return ModelRecord{r.Text(row, 0), r.Bytes(row, 1), r.Int(row, 2), r.Int(row, 3), r.Int(row, 4)};
}

absl::StatusOr<ModelRecord> ReadModel(PgConn& conn, std::string_view name) {
  FMPC_ASSIGN_OR_RETURN(
      PgResult r, conn.Query(absl::StrCat(internal::AbslView(kModelColumns), " WHERE name = $1"),
                             {PgText(name)}, "models: read"));
  if (r.rows() == 0) return NoSuchModel(name);
  return ModelAt(r, 0);
}

absl::Status SetActivePointer(PgConn& conn, int64_t model_id, int64_t version, int64_t now_us) {
  return conn
      .Query("UPDATE models SET active_version = $2, updated_us = $3 WHERE id = $1",
             {PgInt(model_id), PgInt(version), PgInt(now_us)}, "models: set active")
      .status();
}

absl::Status PushActivation(PgConn& conn, int64_t model_id, int64_t version) {
  const int64_t now_us = NowUs();
  FMPC_RETURN_IF_ERROR(
      conn.Query("INSERT INTO rule_set_activations(model_id, seq, version, activated_us) "
                 "SELECT $1, coalesce(max(seq), 0) + 1, $2, $3 FROM rule_set_activations "
                 "WHERE model_id = $1",
                 {PgInt(model_id), PgInt(version), PgInt(now_us)}, "rule sets: activate")
          .status());
  return SetActivePointer(conn, model_id, version, now_us);
}

std::vector<PgParam> NewRuleSetParams(int64_t model_id, int64_t version, int64_t now_us,
                                      const NewRuleSet& set) {
  const RuleSetStats& st = set.stats;
  return {PgInt(model_id),
          PgInt(version),
          PgInt(now_us),
          PgInt(set.mode),
          PgInt(set.from_us),
          PgInt(set.to_us),
          PgInt(st.raw_rule_count),
          PgInt(st.incremental_rule_count),
          PgInt(st.fractal_rule_count),
          PgInt(st.quiescent_rule_count),
          PgFloat(st.fractal_dimension),
          PgInt(st.r_memory_bytes),
          PgInt(st.s_memory_bytes),
          PgFloat(st.build_seconds),
          PgInt(st.samples_used),
          PgInt(st.segments),
          PgBytes(set.r_blob),
          PgBytes(set.s_blob),
          PgBytes(set.arx_blob),
          PgBytes(set.validation),
          PgBytes(set.lmn_blob)};
}

constexpr std::string_view kInfoColumns =
    "r.version, r.created_us, r.mode, r.from_us, r.to_us, r.raw_rule_count, "
    "r.incremental_rule_count, r.fractal_rule_count, r.quiescent_rule_count, "
    "r.fractal_dimension, r.r_memory_bytes, r.s_memory_bytes, r.build_seconds, r.samples_used, "
    "r.segments, octet_length(r.r_blob), octet_length(r.s_blob), "
    "coalesce(m.active_version, 0) = r.version, r.validation";

RuleSetInfo InfoAt(const PgResult& r, int row, std::string_view model) {
  RuleSetInfo info;
  info.model = std::string(model);
  info.version = r.Int(row, 0);
  info.created_us = r.Int(row, 1);
  info.mode = static_cast<int32_t>(r.Int(row, 2));
  info.from_us = r.Int(row, 3);
  info.to_us = r.Int(row, 4);
  info.stats.raw_rule_count = r.Int(row, 5);
  info.stats.incremental_rule_count = r.Int(row, 6);
  info.stats.fractal_rule_count = r.Int(row, 7);
  info.stats.quiescent_rule_count = r.Int(row, 8);
  info.stats.fractal_dimension = r.Float(row, 9);
  info.stats.r_memory_bytes = r.Int(row, 10);
  info.stats.s_memory_bytes = r.Int(row, 11);
  info.stats.build_seconds = r.Float(row, 12);
  info.stats.samples_used = r.Int(row, 13);
  info.stats.segments = r.Int(row, 14);
  info.r_blob_bytes = r.Int(row, 15);
  info.s_blob_bytes = r.Int(row, 16);
  info.active = r.Text(row, 17) == "t";
  info.validation = r.Bytes(row, 18);
  return info;
}

absl::Status NoSuchVersion(std::string_view model, int64_t version) {
  return absl::NotFoundError(
      absl::StrCat("version: model '", std::string(model), "' has no rule-set version ", version));
}

}  // namespace

absl::StatusOr<ModelRecord> PgStore::CreateModel(std::string_view name, std::string_view spec,
                                                 const std::vector<TagUnit>& tags) {
  FMPC_RETURN_IF_ERROR(ValidateNewModel(name, tags));
  ModelRecord record{std::string(name), std::string(spec), NowUs(), 0, 0};
  record.updated_us = record.created_us;
  const absl::Status written = WithConnection(*pool_, [&](PgConn& conn) {
    return InTransaction(conn, "models: create", [&]() -> absl::Status {
      FMPC_ASSIGN_OR_RETURN(
          PgResult r,
          conn.Query("INSERT INTO models(name, spec, created_us, updated_us, active_version)"
                     " VALUES($1, $2, $3, $3, NULL) ON CONFLICT (name) DO NOTHING",
                     {PgText(record.name), PgBytes(record.spec), PgInt(record.created_us)},
                     "models: create"));
      if (r.Affected() == 0) {
        return absl::AlreadyExistsError(
            absl::StrCat("name: model '", record.name, "' already exists"));
      }
      for (const TagUnit& t : tags) {
        FMPC_RETURN_IF_ERROR(internal::UpsertTagUnit(conn, t.tag, t.unit, record.created_us));
      }
      return absl::OkStatus();
    });
  });
  if (!written.ok()) return written;
  return record;
}

absl::StatusOr<ModelRecord> PgStore::GetModel(std::string_view name) {
  return WithConnection(*pool_, [&](PgConn& conn) { return ReadModel(conn, name); });
}

absl::StatusOr<std::vector<ModelRecord>> PgStore::ListModels() {
  return WithConnection(*pool_, [&](PgConn& conn) -> absl::StatusOr<std::vector<ModelRecord>> {
    FMPC_ASSIGN_OR_RETURN(PgResult r, conn.Query(absl::StrCat(internal::AbslView(kModelColumns),
                                                              " ORDER BY name COLLATE \"C\""),
                                                 {}, "models: list"));
    std::vector<ModelRecord> out;
    out.reserve(static_cast<size_t>(r.rows()));
    for (int row = 0; row < r.rows(); ++row) out.push_back(ModelAt(r, row));
    return out;
  });
}

absl::StatusOr<int64_t> PgStore::DeleteModel(std::string_view name) {
  int64_t deleted = 0;
  const absl::Status written = WithConnection(*pool_, [&](PgConn& conn) {
    return InTransaction(conn, "models: delete", [&]() -> absl::Status {
      FMPC_ASSIGN_OR_RETURN(const ModelRow key, LockModel(conn, name, RowLock::kDelete));
      // Children first, explicitly: the foreign keys are a guard, not the mechanism.
      for (std::string_view sql :
           {"DELETE FROM rule_set_activations WHERE model_id = $1",
            "DELETE FROM rule_sets WHERE model_id = $1", "DELETE FROM moves WHERE model_id = $1",
            "DELETE FROM models WHERE id = $1"}) {
        FMPC_ASSIGN_OR_RETURN(PgResult r, conn.Query(sql, {PgInt(key.id)}, "models: delete"));
        if (sql.find("rule_sets ") != std::string_view::npos) deleted = r.Affected();
      }
      return absl::OkStatus();
    });
  });
  if (!written.ok()) return written;
  return deleted;
}

absl::StatusOr<RuleSetInfo> PgStore::AddRuleSet(std::string_view model, const NewRuleSet& set,
                                                bool activate) {
  RuleSetInfo info = InfoOfNewRuleSet(model, set, NowUs());
  info.active = activate;
  const absl::Status written = WithConnection(*pool_, [&](PgConn& conn) {
    return InTransaction(conn, "rule sets: add", [&]() -> absl::Status {
      FMPC_ASSIGN_OR_RETURN(const ModelRow key, LockModel(conn, model));
      FMPC_ASSIGN_OR_RETURN(
          PgResult next,
          conn.Query("SELECT coalesce(max(version), 0) + 1 FROM rule_sets WHERE model_id = $1",
                     {PgInt(key.id)}, "rule sets: next version"));
      info.version = next.Int(0, 0);
      FMPC_RETURN_IF_ERROR(
          conn.Query("INSERT INTO rule_sets(model_id, version, created_us, mode, from_us, to_us,"
                     " raw_rule_count, incremental_rule_count, fractal_rule_count,"
                     " quiescent_rule_count, fractal_dimension, r_memory_bytes, s_memory_bytes,"
                     " build_seconds, samples_used, segments, r_blob, s_blob, arx_blob,"
                     " validation, lmn_blob) VALUES($1, $2, $3, $4, $5, $6, $7, $8, $9, $10,"
                     " $11, $12, $13, $14, $15, $16, $17, $18, $19, $20, $21)",
                     NewRuleSetParams(key.id, info.version, info.created_us, set), "rule sets: add")
              .status());
      if (activate) FMPC_RETURN_IF_ERROR(PushActivation(conn, key.id, info.version));
      return absl::OkStatus();
    });
  });
  if (!written.ok()) return written;
  return info;
}

absl::StatusOr<std::vector<RuleSetInfo>> PgStore::ListRuleSets(std::string_view model) {
  return WithConnection(*pool_, [&](PgConn& conn) {
    return InSnapshot<std::vector<RuleSetInfo>>(
        conn, "rule sets: list", [&]() -> absl::StatusOr<std::vector<RuleSetInfo>> {
          FMPC_RETURN_IF_ERROR(ReadModel(conn, model).status());
          FMPC_ASSIGN_OR_RETURN(PgResult r,
                                conn.Query(absl::StrCat("SELECT ", internal::AbslView(kInfoColumns),
                                                        " FROM rule_sets r JOIN models m ON m.id ="
                                                        " r.model_id WHERE m.name = $1"
                                                        " ORDER BY r.version DESC"),
                                           {PgText(model)}, "rule sets: list"));
          std::vector<RuleSetInfo> list;
          list.reserve(static_cast<size_t>(r.rows()));
          for (int row = 0; row < r.rows(); ++row) list.push_back(InfoAt(r, row, model));
          return list;
        });
  });
}

absl::StatusOr<RuleSet> PgStore::GetRuleSet(std::string_view model, int64_t version) {
  if (version < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("version: must be >= 0 (0 = active), got ", version));
  }
  return WithConnection(*pool_, [&](PgConn& conn) {
    return InSnapshot<RuleSet>(conn, "rule set: read", [&]() -> absl::StatusOr<RuleSet> {
      FMPC_ASSIGN_OR_RETURN(const ModelRecord record, ReadModel(conn, model));
      int64_t wanted = version;
      if (wanted == 0) {
        if (record.active_version == 0) {
          return absl::FailedPreconditionError(
              absl::StrCat("model '", std::string(model), "': no active rule set"));
        }
        wanted = record.active_version;
      }
      FMPC_ASSIGN_OR_RETURN(
          PgResult r,
          conn.Query(absl::StrCat("SELECT ", internal::AbslView(kInfoColumns),
                                  ", r.r_blob, r.s_blob, r.arx_blob, r.lmn_blob FROM rule_sets r"
                                  " JOIN models m ON m.id = r.model_id WHERE m.name = $1 AND"
                                  " r.version = $2"),
                     {PgText(model), PgInt(wanted)}, "rule set: read"));
      if (r.rows() == 0) return NoSuchVersion(model, wanted);
      return RuleSet{InfoAt(r, 0, model), r.Bytes(0, 19), r.Bytes(0, 20), r.Bytes(0, 21),
                     r.Bytes(0, 22)};
    });
  });
}

absl::StatusOr<Activation> PgStore::ActivateRuleSet(std::string_view model, int64_t version) {
  if (version < 1) {
    return absl::InvalidArgumentError(absl::StrCat("version: must be >= 1, got ", version));
  }
  Activation result;
  const absl::Status written = WithConnection(*pool_, [&](PgConn& conn) {
    return InTransaction(conn, "rule sets: activate", [&]() -> absl::Status {
      FMPC_ASSIGN_OR_RETURN(const ModelRow key, LockModel(conn, model));
      FMPC_ASSIGN_OR_RETURN(
          PgResult exists,
          conn.Query("SELECT 1 FROM rule_sets WHERE model_id = $1 AND version = $2",
                     {PgInt(key.id), PgInt(version)}, "rule sets: find version"));
      if (exists.rows() == 0) return NoSuchVersion(model, version);
      result = Activation{version, key.active_version};
      if (key.active_version == version) return absl::OkStatus();  // Already active.
      return PushActivation(conn, key.id, version);
    });
  });
  if (!written.ok()) return written;
  return result;
}

absl::StatusOr<Activation> PgStore::RollbackRuleSet(std::string_view model) {
  Activation result;
  const absl::Status written = WithConnection(*pool_, [&](PgConn& conn) {
    return InTransaction(conn, "rule sets: roll back", [&]() -> absl::Status {
      FMPC_ASSIGN_OR_RETURN(const ModelRow key, LockModel(conn, model));
      FMPC_ASSIGN_OR_RETURN(PgResult top,
                            conn.Query("SELECT seq, version FROM rule_set_activations WHERE"
                                       " model_id = $1 ORDER BY seq DESC LIMIT 2",
                                       {PgInt(key.id)}, "rule sets: history"));
      if (top.rows() < 2) {
        return absl::FailedPreconditionError(absl::StrCat(
            "model '", std::string(model), "': no earlier activation to roll back to"));
      }
      FMPC_RETURN_IF_ERROR(
          conn.Query("DELETE FROM rule_set_activations WHERE model_id = $1 AND seq = $2",
                     {PgInt(key.id), PgInt(top.Int(0, 0))}, "rule sets: pop activation")
              .status());
      FMPC_RETURN_IF_ERROR(SetActivePointer(conn, key.id, top.Int(1, 1), NowUs()));
      result = Activation{top.Int(1, 1), key.active_version};
      return absl::OkStatus();
    });
  });
  if (!written.ok()) return written;
  return result;
}

// ---------------------------------------------------------------------------------------------
// The audit of moves

void PgStore::AppendMoveAsync(std::string_view model, int64_t time_us, std::string record,
                              int64_t keep_per_model, std::function<void(absl::Status)> done) {
  if (keep_per_model < 1) keep_per_model = 1;
  // A refusal reaches `done` too.
  (void)writer_->Submit(
      [model = std::string(model), time_us, record = std::move(record),
       keep_per_model](PgConn& conn) -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(PgResult id, conn.Query("SELECT id FROM models WHERE name = $1",
                                                      {PgText(model)}, "moves: find model"));
        if (id.rows() == 0) return NoSuchModel(model);
        const PgParam model_id = PgInt(id.Int(0, 0));
        FMPC_RETURN_IF_ERROR(
            conn.Query("INSERT INTO moves(model_id, time_us, record) VALUES($1, $2, $3)",
                       {model_id, PgInt(time_us), PgBytes(record)}, "moves: append")
                .status());
        // Retention: everything older than the model's keep_per_model-th newest record goes.
        return conn
            .Query(
                "DELETE FROM moves WHERE model_id = $1 AND id <= (SELECT id FROM moves WHERE "
                "model_id = $1 ORDER BY id DESC LIMIT 1 OFFSET $2)",
                {model_id, PgInt(keep_per_model)}, "moves: trim")
            .status();
      },
      1, absl::ZeroDuration(),
      [done = std::move(done)](absl::Status s) {
        if (done) done(std::move(s));
      });
}

absl::StatusOr<std::vector<StoredMove>> PgStore::ListMoves(std::string_view model, int64_t limit,
                                                           int64_t before_id) {
  if (limit < 1 || limit > kMaxListedMoves) {
    return absl::InvalidArgumentError(
        absl::StrCat("limit: must be in [1, ", kMaxListedMoves, "], got ", limit));
  }
  return WithConnection(*pool_, [&](PgConn& conn) -> absl::StatusOr<std::vector<StoredMove>> {
    FMPC_ASSIGN_OR_RETURN(PgResult id, conn.Query("SELECT id FROM models WHERE name = $1",
                                                  {PgText(model)}, "moves: find model"));
    if (id.rows() == 0) return NoSuchModel(model);
    FMPC_ASSIGN_OR_RETURN(
        PgResult r,
        conn.Query(
            "SELECT id, time_us, record FROM moves WHERE model_id = $1 AND id < $2 "
            "ORDER BY id DESC LIMIT $3",
            {PgInt(id.Int(0, 0)),
             PgInt(before_id > 0 ? before_id : std::numeric_limits<int64_t>::max()), PgInt(limit)},
            "moves: list"));
    std::vector<StoredMove> out;
    out.reserve(static_cast<size_t>(r.rows()));
    for (int row = 0; row < r.rows(); ++row) {
      out.push_back(StoredMove{r.Int(row, 0), r.Int(row, 1), r.Bytes(row, 2)});
    }
    return out;
  });
}

}  // namespace fmpc
