// SqliteStore: the RuleSetRepository half (models, rule-set versions, activation history).
// Writes run on the writer thread, each as one operation of a group transaction; reads run on a
// reader connection inside one read transaction.
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "storage/internal/model_lookup.h"
#include "storage/internal/reader_pool.h"
#include "storage/internal/sqlite.h"
#include "storage/internal/writer.h"
#include "storage/sqlite_store.h"

namespace fmpc {

using internal::ReaderConnection;
using internal::ReaderPool;
using internal::ScopedReset;
using internal::SqliteStmt;
using internal::WriteContext;

namespace internal {

absl::Status NoSuchModel(std::string_view name) {
  return absl::NotFoundError(absl::StrCat("model: no model named '", AbslView(name), "'"));
}

absl::StatusOr<ModelKey> FindModel(WriteContext& ctx, std::string_view name) {
  FMPC_ASSIGN_OR_RETURN(
      SqliteStmt * stmt,
      ctx.Stmt("SELECT id, coalesce(active_version, 0) FROM models WHERE name = ?1"));
  ScopedReset reset(*stmt);
  FMPC_RETURN_IF_ERROR(stmt->BindText(1, name));
  FMPC_ASSIGN_OR_RETURN(const bool row, stmt->Step());
  if (!row) return NoSuchModel(name);
  return ModelKey{stmt->ColumnInt64(0), stmt->ColumnInt64(1)};
}

}  // namespace internal

namespace {

using internal::FindModel;
using internal::ModelKey;
using internal::NoSuchModel;

int64_t NowUs() { return absl::ToUnixMicros(absl::Now()); }

absl::StatusOr<bool> VersionExists(WriteContext& ctx, int64_t model_id, int64_t version) {
  FMPC_ASSIGN_OR_RETURN(SqliteStmt * stmt,
                        ctx.Stmt("SELECT 1 FROM rule_sets WHERE model_id = ?1 AND version = ?2"));
  ScopedReset reset(*stmt);
  FMPC_RETURN_IF_ERROR(stmt->BindInt64(1, model_id));
  FMPC_RETURN_IF_ERROR(stmt->BindInt64(2, version));
  return stmt->Step();
}

absl::Status SetActivePointer(WriteContext& ctx, int64_t model_id, int64_t version,
                              int64_t now_us) {
  return ctx.RunWithInts("UPDATE models SET active_version = ?2, updated_us = ?3 WHERE id = ?1",
                         {model_id, version, now_us});
}

// Pushes `version` on the activation history and moves the pointer, in the caller's transaction.
absl::Status PushActivation(WriteContext& ctx, int64_t model_id, int64_t version) {
  const int64_t now_us = NowUs();
  FMPC_RETURN_IF_ERROR(
      ctx.RunWithInts("INSERT INTO rule_set_activations(model_id, seq, version, activated_us) "
                      "SELECT ?1, coalesce(max(seq), 0) + 1, ?2, ?3 FROM rule_set_activations "
                      "WHERE model_id = ?1",
                      {model_id, version, now_us}));
  return SetActivePointer(ctx, model_id, version, now_us);
}

absl::Status BindNewRuleSet(SqliteStmt& stmt, int64_t model_id, int64_t version, int64_t now_us,
                            const NewRuleSet& set) {
  const RuleSetStats& st = set.stats;
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(1, model_id));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(2, version));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(3, now_us));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(4, set.mode));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(5, set.from_us));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(6, set.to_us));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(7, st.raw_rule_count));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(8, st.incremental_rule_count));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(9, st.fractal_rule_count));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(10, st.quiescent_rule_count));
  FMPC_RETURN_IF_ERROR(stmt.BindDouble(11, st.fractal_dimension));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(12, st.r_memory_bytes));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(13, st.s_memory_bytes));
  FMPC_RETURN_IF_ERROR(stmt.BindDouble(14, st.build_seconds));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(15, st.samples_used));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(16, st.segments));
  FMPC_RETURN_IF_ERROR(stmt.BindBlob(17, set.r_blob));
  FMPC_RETURN_IF_ERROR(stmt.BindBlob(18, set.s_blob));
  FMPC_RETURN_IF_ERROR(stmt.BindBlob(19, set.arx_blob));
  FMPC_RETURN_IF_ERROR(stmt.BindBlob(20, set.validation));
  return stmt.BindBlob(21, set.lmn_blob);
}

constexpr std::string_view kInfoColumns =
    "r.version, r.created_us, r.mode, r.from_us, r.to_us, r.raw_rule_count, "
    "r.incremental_rule_count, r.fractal_rule_count, r.quiescent_rule_count, "
    "r.fractal_dimension, r.r_memory_bytes, r.s_memory_bytes, r.build_seconds, r.samples_used, "
    "r.segments, length(r.r_blob), length(r.s_blob), "
    "coalesce(m.active_version, 0) = r.version, r.validation";

RuleSetInfo ReadInfo(const SqliteStmt& stmt, std::string_view model) {
  RuleSetInfo info;
  info.model = std::string(model);
  info.version = stmt.ColumnInt64(0);
  info.created_us = stmt.ColumnInt64(1);
  info.mode = static_cast<int32_t>(stmt.ColumnInt64(2));
  info.from_us = stmt.ColumnInt64(3);
  info.to_us = stmt.ColumnInt64(4);
  info.stats.raw_rule_count = stmt.ColumnInt64(5);
  info.stats.incremental_rule_count = stmt.ColumnInt64(6);
  info.stats.fractal_rule_count = stmt.ColumnInt64(7);
  info.stats.quiescent_rule_count = stmt.ColumnInt64(8);
  info.stats.fractal_dimension = stmt.ColumnDouble(9);
  info.stats.r_memory_bytes = stmt.ColumnInt64(10);
  info.stats.s_memory_bytes = stmt.ColumnInt64(11);
  info.stats.build_seconds = stmt.ColumnDouble(12);
  info.stats.samples_used = stmt.ColumnInt64(13);
  info.stats.segments = stmt.ColumnInt64(14);
  info.r_blob_bytes = stmt.ColumnInt64(15);
  info.s_blob_bytes = stmt.ColumnInt64(16);
  info.active = stmt.ColumnInt64(17) != 0;
  info.validation = stmt.ColumnBlob(18);
  return info;
}

// Reader side.
absl::StatusOr<ModelRecord> ReadModel(ReaderConnection& conn, std::string_view name) {
  FMPC_ASSIGN_OR_RETURN(SqliteStmt * stmt,
                        conn.Stmt("SELECT name, spec, created_us, updated_us, "
                                  "coalesce(active_version, 0) FROM models WHERE name = ?1"));
  ScopedReset reset(*stmt);
  FMPC_RETURN_IF_ERROR(stmt->BindText(1, name));
  FMPC_ASSIGN_OR_RETURN(const bool row, stmt->Step());
  if (!row) return NoSuchModel(name);
  return ModelRecord{stmt->ColumnText(0), stmt->ColumnBlob(1), stmt->ColumnInt64(2),
                     stmt->ColumnInt64(3), stmt->ColumnInt64(4)};
}

}  // namespace

absl::StatusOr<ModelRecord> SqliteStore::CreateModel(std::string_view name, std::string_view spec,
                                                     const std::vector<TagUnit>& tags) {
  FMPC_RETURN_IF_ERROR(ValidateNewModel(name, tags));
  ModelRecord record{std::string(name), std::string(spec), NowUs(), 0, 0};
  record.updated_us = record.created_us;
  const absl::Status write_status = writer_->Run(
      [&record, &tags](WriteContext& ctx) -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(
            SqliteStmt * stmt,
            ctx.Stmt("INSERT INTO models(name, spec, created_us, updated_us, active_version) "
                     "VALUES(?1, ?2, ?3, ?3, NULL) ON CONFLICT(name) DO NOTHING"));
        {
          ScopedReset reset(*stmt);
          FMPC_RETURN_IF_ERROR(stmt->BindText(1, record.name));
          FMPC_RETURN_IF_ERROR(stmt->BindBlob(2, record.spec));
          FMPC_RETURN_IF_ERROR(stmt->BindInt64(3, record.created_us));
          FMPC_RETURN_IF_ERROR(stmt->Run());
        }
        if (sqlite3_changes(ctx.db().get()) == 0) {
          return absl::AlreadyExistsError(
              absl::StrCat("name: model '", record.name, "' already exists"));
        }
        for (const TagUnit& t : tags) {
          FMPC_RETURN_IF_ERROR(ctx.SetTagUnit(t.tag, t.unit, record.created_us));
        }
        return absl::OkStatus();
      },
      1);
  if (!write_status.ok()) return write_status;
  return record;
}

absl::StatusOr<ModelRecord> SqliteStore::GetModel(std::string_view name) {
  ReaderPool::Lease conn = readers_->Acquire();
  return ReadModel(*conn, name);
}

absl::StatusOr<std::vector<ModelRecord>> SqliteStore::ListModels() {
  ReaderPool::Lease conn = readers_->Acquire();
  FMPC_ASSIGN_OR_RETURN(SqliteStmt * stmt,
                        conn->Stmt("SELECT name, spec, created_us, updated_us, "
                                   "coalesce(active_version, 0) FROM models ORDER BY name"));
  ScopedReset reset(*stmt);
  std::vector<ModelRecord> out;
  for (;;) {
    FMPC_ASSIGN_OR_RETURN(const bool row, stmt->Step());
    if (!row) break;
    out.push_back(ModelRecord{stmt->ColumnText(0), stmt->ColumnBlob(1), stmt->ColumnInt64(2),
                              stmt->ColumnInt64(3), stmt->ColumnInt64(4)});
  }
  return out;
}

absl::StatusOr<int64_t> SqliteStore::DeleteModel(std::string_view name) {
  int64_t deleted = 0;
  const absl::Status write_status = writer_->Run(
      [name, &deleted](WriteContext& ctx) -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(const ModelKey key, FindModel(ctx, name));
        // Children first, explicitly: the foreign keys are a guard, not the mechanism.
        for (std::string_view sql :
             {"DELETE FROM rule_set_activations WHERE model_id = ?1",
              "DELETE FROM rule_sets WHERE model_id = ?1", "DELETE FROM moves WHERE model_id = ?1",
              "DELETE FROM models WHERE id = ?1"}) {
          FMPC_RETURN_IF_ERROR(ctx.RunWithInts(sql, {key.id}));
          if (sql.find("rule_sets ") != std::string_view::npos) {
            deleted = sqlite3_changes(ctx.db().get());
          }
        }
        return absl::OkStatus();
      },
      1);
  if (!write_status.ok()) return write_status;
  return deleted;
}

absl::StatusOr<RuleSetInfo> SqliteStore::AddRuleSet(std::string_view model, const NewRuleSet& set,
                                                    bool activate) {
  RuleSetInfo info = InfoOfNewRuleSet(model, set, NowUs());
  info.active = activate;
  // Weight the queue by blob size so that huge rule sets count like many samples.
  const int64_t weight = 1 + info.r_blob_bytes / 64 + info.s_blob_bytes / 64;
  const absl::Status write_status = writer_->Run(
      [&info, &set, activate](WriteContext& ctx) -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(const ModelKey key, FindModel(ctx, info.model));
        {
          FMPC_ASSIGN_OR_RETURN(
              SqliteStmt * next,
              ctx.Stmt("SELECT coalesce(max(version), 0) + 1 FROM rule_sets WHERE model_id = ?1"));
          ScopedReset reset(*next);
          FMPC_RETURN_IF_ERROR(next->BindInt64(1, key.id));
          FMPC_RETURN_IF_ERROR(next->Step().status());
          info.version = next->ColumnInt64(0);
        }
        {
          FMPC_ASSIGN_OR_RETURN(
              SqliteStmt * insert,
              ctx.Stmt("INSERT INTO rule_sets(model_id, version, created_us, mode, from_us, to_us,"
                       " raw_rule_count, incremental_rule_count, fractal_rule_count,"
                       " quiescent_rule_count, fractal_dimension, r_memory_bytes, s_memory_bytes,"
                       " build_seconds, samples_used, segments, r_blob, s_blob, arx_blob,"
                       " validation, lmn_blob) VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10,"
                       " ?11, ?12, ?13, ?14, ?15, ?16, ?17, ?18, ?19, ?20, ?21)"));
          ScopedReset reset(*insert);
          FMPC_RETURN_IF_ERROR(BindNewRuleSet(*insert, key.id, info.version, info.created_us, set));
          FMPC_RETURN_IF_ERROR(insert->Run());
        }
        if (activate) FMPC_RETURN_IF_ERROR(PushActivation(ctx, key.id, info.version));
        return absl::OkStatus();
      },
      weight);
  if (!write_status.ok()) return write_status;
  return info;
}

absl::StatusOr<std::vector<RuleSetInfo>> SqliteStore::ListRuleSets(std::string_view model) {
  ReaderPool::Lease conn = readers_->Acquire();
  FMPC_RETURN_IF_ERROR(conn->db.Exec("BEGIN", "rule sets: begin read"));
  absl::StatusOr<std::vector<RuleSetInfo>> out = [&]() -> absl::StatusOr<std::vector<RuleSetInfo>> {
    FMPC_RETURN_IF_ERROR(ReadModel(*conn, model).status());
    FMPC_ASSIGN_OR_RETURN(
        SqliteStmt * stmt,
        conn->Stmt(absl::StrCat("SELECT ", internal::AbslView(kInfoColumns),
                                " FROM rule_sets r JOIN models m ON m.id = r.model_id"
                                " WHERE m.name = ?1 ORDER BY r.version DESC")));
    ScopedReset reset(*stmt);
    FMPC_RETURN_IF_ERROR(stmt->BindText(1, model));
    std::vector<RuleSetInfo> list;
    for (;;) {
      FMPC_ASSIGN_OR_RETURN(const bool row, stmt->Step());
      if (!row) break;
      list.push_back(ReadInfo(*stmt, model));
    }
    return list;
  }();
  (void)conn->db.Exec("COMMIT", "rule sets: end read");
  return out;
}

absl::StatusOr<RuleSet> SqliteStore::GetRuleSet(std::string_view model, int64_t version) {
  if (version < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("version: must be >= 0 (0 = active), got ", version));
  }
  ReaderPool::Lease conn = readers_->Acquire();
  FMPC_RETURN_IF_ERROR(conn->db.Exec("BEGIN", "rule set: begin read"));
  absl::StatusOr<RuleSet> out = [&]() -> absl::StatusOr<RuleSet> {
    FMPC_ASSIGN_OR_RETURN(const ModelRecord record, ReadModel(*conn, model));
    int64_t wanted = version;
    if (wanted == 0) {
      if (record.active_version == 0) {
        return absl::FailedPreconditionError(
            absl::StrCat("model '", internal::AbslView(model), "': no active rule set"));
      }
      wanted = record.active_version;
    }
    FMPC_ASSIGN_OR_RETURN(
        SqliteStmt * stmt,
        conn->Stmt(absl::StrCat(
            "SELECT ", internal::AbslView(kInfoColumns),
            ", r.r_blob, r.s_blob, r.arx_blob, r.lmn_blob FROM rule_sets r JOIN models m"
            " ON m.id = r.model_id WHERE m.name = ?1 AND r.version = ?2")));
    ScopedReset reset(*stmt);
    FMPC_RETURN_IF_ERROR(stmt->BindText(1, model));
    FMPC_RETURN_IF_ERROR(stmt->BindInt64(2, wanted));
    FMPC_ASSIGN_OR_RETURN(const bool row, stmt->Step());
    if (!row) {
      return absl::NotFoundError(absl::StrCat("version: model '", internal::AbslView(model),
                                              "' has no rule-set version ", wanted));
    }
    return RuleSet{ReadInfo(*stmt, model), stmt->ColumnBlob(19), stmt->ColumnBlob(20),
                   stmt->ColumnBlob(21), stmt->ColumnBlob(22)};
  }();
  (void)conn->db.Exec("COMMIT", "rule set: end read");
  return out;
}

absl::StatusOr<Activation> SqliteStore::ActivateRuleSet(std::string_view model, int64_t version) {
  if (version < 1) {
    return absl::InvalidArgumentError(absl::StrCat("version: must be >= 1, got ", version));
  }
  Activation result;
  const absl::Status write_status = writer_->Run(
      [model, version, &result](WriteContext& ctx) -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(const ModelKey key, FindModel(ctx, model));
        FMPC_ASSIGN_OR_RETURN(const bool exists, VersionExists(ctx, key.id, version));
        if (!exists) {
          return absl::NotFoundError(absl::StrCat("version: model '", internal::AbslView(model),
                                                  "' has no rule-set version ", version));
        }
        result = Activation{version, key.active_version};
        if (key.active_version == version) return absl::OkStatus();  // Already active.
        return PushActivation(ctx, key.id, version);
      },
      1);
  if (!write_status.ok()) return write_status;
  return result;
}

absl::StatusOr<Activation> SqliteStore::RollbackRuleSet(std::string_view model) {
  Activation result;
  const absl::Status write_status = writer_->Run(
      [model, &result](WriteContext& ctx) -> absl::Status {
        FMPC_ASSIGN_OR_RETURN(const ModelKey key, FindModel(ctx, model));
        FMPC_ASSIGN_OR_RETURN(
            SqliteStmt * top,
            ctx.Stmt("SELECT seq, version FROM rule_set_activations WHERE model_id = ?1"
                     " ORDER BY seq DESC LIMIT 2"));
        int64_t top_seq = 0;
        int64_t below_version = 0;
        int rows = 0;
        {
          ScopedReset reset(*top);
          FMPC_RETURN_IF_ERROR(top->BindInt64(1, key.id));
          for (;;) {
            FMPC_ASSIGN_OR_RETURN(const bool row, top->Step());
            if (!row) break;
            if (rows == 0) top_seq = top->ColumnInt64(0);
            if (rows == 1) below_version = top->ColumnInt64(1);
            ++rows;
          }
        }
        if (rows < 2) {
          return absl::FailedPreconditionError(absl::StrCat(
              "model '", internal::AbslView(model), "': no earlier activation to roll back to"));
        }
        FMPC_RETURN_IF_ERROR(
            ctx.RunWithInts("DELETE FROM rule_set_activations WHERE model_id = ?1 AND seq = ?2",
                            {key.id, top_seq}));
        FMPC_RETURN_IF_ERROR(SetActivePointer(ctx, key.id, below_version, NowUs()));
        result = Activation{below_version, key.active_version};
        return absl::OkStatus();
      },
      1);
  if (!write_status.ok()) return write_status;
  return result;
}

}  // namespace fmpc
