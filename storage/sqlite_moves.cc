// SqliteStore: the MoveAudit half (storage/move_audit.h). A record is appended by the writer
// thread with the next group commit, without blocking the caller; the model's oldest records
// beyond its limit are deleted in the same operation.
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "storage/internal/model_lookup.h"
#include "storage/internal/reader_pool.h"
#include "storage/internal/sqlite.h"
#include "storage/internal/writer.h"
#include "storage/sqlite_store.h"

namespace fmpc {

using internal::ReaderPool;
using internal::ScopedReset;
using internal::SqliteStmt;
using internal::WriteContext;

namespace {

absl::Status AppendMove(WriteContext& ctx, std::string_view model, int64_t time_us,
                        const std::string& record, int64_t keep_per_model) {
  FMPC_ASSIGN_OR_RETURN(const internal::ModelKey key, internal::FindModel(ctx, model));
  {
    FMPC_ASSIGN_OR_RETURN(
        SqliteStmt * insert,
        ctx.Stmt("INSERT INTO moves(model_id, time_us, record) VALUES(?1, ?2, ?3)"));
    ScopedReset reset(*insert);
    FMPC_RETURN_IF_ERROR(insert->BindInt64(1, key.id));
    FMPC_RETURN_IF_ERROR(insert->BindInt64(2, time_us));
    FMPC_RETURN_IF_ERROR(insert->BindBlob(3, record));
    FMPC_RETURN_IF_ERROR(insert->Run());
  }
  // Retention: everything older than the model's keep_per_model-th newest record goes.
  return ctx.RunWithInts(
      "DELETE FROM moves WHERE model_id = ?1 AND id <= (SELECT id FROM moves WHERE "
      "model_id = ?1 ORDER BY id DESC LIMIT 1 OFFSET ?2)",
      {key.id, keep_per_model});
}

}  // namespace

void SqliteStore::AppendMoveAsync(std::string_view model, int64_t time_us, std::string record,
                                  int64_t keep_per_model, std::function<void(absl::Status)> done) {
  if (keep_per_model < 1) keep_per_model = 1;
  writer_->Submit(
      [model = std::string(model), time_us, record = std::move(record), keep_per_model](
          WriteContext& ctx) { return AppendMove(ctx, model, time_us, record, keep_per_model); },
      1, absl::ZeroDuration(),
      [done = std::move(done)](absl::Status s) {
        if (done) done(std::move(s));
      });
}

absl::StatusOr<std::vector<StoredMove>> SqliteStore::ListMoves(std::string_view model,
                                                               int64_t limit, int64_t before_id) {
  if (limit < 1 || limit > kMaxListedMoves) {
    return absl::InvalidArgumentError(
        absl::StrCat("limit: must be in [1, ", kMaxListedMoves, "], got ", limit));
  }
  ReaderPool::Lease conn = readers_->Acquire();
  FMPC_ASSIGN_OR_RETURN(SqliteStmt * find, conn->Stmt("SELECT id FROM models WHERE name = ?1"));
  int64_t model_id = 0;
  {
    ScopedReset reset(*find);
    FMPC_RETURN_IF_ERROR(find->BindText(1, model));
    FMPC_ASSIGN_OR_RETURN(const bool row, find->Step());
    if (!row) return internal::NoSuchModel(model);
    model_id = find->ColumnInt64(0);
  }
  FMPC_ASSIGN_OR_RETURN(
      SqliteStmt * stmt,
      conn->Stmt("SELECT id, time_us, record FROM moves WHERE model_id = ?1 AND id < ?2 "
                 "ORDER BY id DESC LIMIT ?3"));
  ScopedReset reset(*stmt);
  FMPC_RETURN_IF_ERROR(stmt->BindInt64(1, model_id));
  FMPC_RETURN_IF_ERROR(
      stmt->BindInt64(2, before_id > 0 ? before_id : std::numeric_limits<int64_t>::max()));
  FMPC_RETURN_IF_ERROR(stmt->BindInt64(3, limit));
  std::vector<StoredMove> out;
  for (;;) {
    FMPC_ASSIGN_OR_RETURN(const bool row, stmt->Step());
    if (!row) break;
    out.push_back(StoredMove{stmt->ColumnInt64(0), stmt->ColumnInt64(1), stmt->ColumnBlob(2)});
  }
  return out;
}

}  // namespace fmpc
