#include "storage/internal/writer.h"

#include <time.h>

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"

namespace fmpc::internal {

absl::StatusOr<SqliteStmt*> WriteContext::Stmt(std::string_view sql) {
  auto it = stmts_.find(AbslView(sql));
  if (it != stmts_.end()) return &it->second;
  absl::StatusOr<SqliteStmt> stmt = db_.Prepare(sql);
  if (!stmt.ok()) return stmt.status();
  auto [pos, inserted] = stmts_.emplace(std::string(sql), *std::move(stmt));
  return &pos->second;
}

absl::Status WriteContext::RunWithInts(std::string_view sql,
                                       std::initializer_list<int64_t> params) {
  absl::StatusOr<SqliteStmt*> stmt = Stmt(sql);
  if (!stmt.ok()) return stmt.status();
  ScopedReset reset(**stmt);
  int index = 1;
  for (const int64_t value : params) {
    if (absl::Status s = (*stmt)->BindInt64(index++, value); !s.ok()) return s;
  }
  return (*stmt)->Run();
}

absl::StatusOr<int64_t> WriteContext::TagId(std::string_view tag, int64_t now_us) {
  auto it = tag_ids_.find(AbslView(tag));
  if (it != tag_ids_.end()) return it->second;
  // Insert-or-ignore then select: one path whether or not the tag already existed.
  absl::StatusOr<SqliteStmt*> insert = Stmt(
      "INSERT INTO tags(name, unit, created_us) VALUES(?1, '', ?2) ON CONFLICT(name) DO NOTHING");
  if (!insert.ok()) return insert.status();
  {
    ScopedReset reset(**insert);
    if (absl::Status s = (*insert)->BindText(1, tag); !s.ok()) return s;
    if (absl::Status s = (*insert)->BindInt64(2, now_us); !s.ok()) return s;
    if (absl::Status s = (*insert)->Run(); !s.ok()) return s;
  }
  absl::StatusOr<SqliteStmt*> select = Stmt("SELECT id FROM tags WHERE name = ?1");
  if (!select.ok()) return select.status();
  ScopedReset reset(**select);
  if (absl::Status s = (*select)->BindText(1, tag); !s.ok()) return s;
  absl::StatusOr<bool> row = (*select)->Step();
  if (!row.ok()) return row.status();
  if (!*row) return absl::InternalError("tags: inserted tag not found");
  const int64_t id = (*select)->ColumnInt64(0);
  tag_ids_.emplace(std::string(tag), id);
  return id;
}

absl::Status WriteContext::SetTagUnit(std::string_view tag, std::string_view unit, int64_t now_us) {
  absl::StatusOr<SqliteStmt*> upsert = Stmt(
      "INSERT INTO tags(name, unit, created_us) VALUES(?1, ?2, ?3) ON CONFLICT(name) DO UPDATE "
      "SET unit = excluded.unit WHERE excluded.unit <> ''");
  if (!upsert.ok()) return upsert.status();
  ScopedReset reset(**upsert);
  if (absl::Status s = (*upsert)->BindText(1, tag); !s.ok()) return s;
  if (absl::Status s = (*upsert)->BindText(2, unit); !s.ok()) return s;
  if (absl::Status s = (*upsert)->BindInt64(3, now_us); !s.ok()) return s;
  return (*upsert)->Run();
}

Writer::Writer(SqliteDb db, WriterOptions options)
    : options_(std::move(options)), ctx_(std::move(db)), queue_(options_.queue) {
  if (options_.checkpoint_pages > 0) sqlite3_wal_hook(ctx_.db().get(), &Writer::WalHook, this);
  thread_ = std::thread([this] { Loop(); });
}

Writer::~Writer() {
  queue_.Stop();
  thread_.join();
  ctx_.FinalizeStatements();
}

void Writer::Submit(Op op, int64_t weight, absl::Duration wait, Done done) {
  (void)PushOrRefuse(queue_, Item{std::move(op), std::max<int64_t>(weight, 1), std::move(done)},
                     wait);
}

absl::Status Writer::Run(Op op, int64_t weight) {
  return WaitForDone([&](Done done) {
    Submit(std::move(op), weight, options_.queue.enqueue_timeout, std::move(done));
  });
}

WriterStats Writer::stats() const {
  absl::MutexLock lock(&mu_);
  return stats_;
}

void Writer::Loop() {
  for (;;) {
    std::deque<Item> group = queue_.NextGroup();
    if (group.empty()) {
      if (queue_.drained_and_stopped()) return;
      continue;
    }
    RunGroup(group);
  }
}

namespace {
int64_t ThreadCpuNs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}
}  // namespace

int Writer::WalHook(void* writer, sqlite3* db, const char* schema, int frames) {
  auto* self = static_cast<Writer*>(writer);
  if (frames >= self->options_.checkpoint_pages) self->Checkpoint(db, schema);
  return SQLITE_OK;  // The commit stands whatever the checkpoint does.
}

void Writer::Checkpoint(sqlite3* db, const char* schema) {
  const int rc = sqlite3_wal_checkpoint_v2(db, schema, SQLITE_CHECKPOINT_PASSIVE, nullptr, nullptr);
  const bool failed = rc != SQLITE_OK && rc != SQLITE_BUSY;
  {
    absl::MutexLock lock(&mu_);
    ++stats_.checkpoints;
    stats_.failed_checkpoints += failed ? 1 : 0;
  }
  if (!failed) {
    if (checkpoint_failures_in_a_row_ > 0 && options_.on_checkpoint) {
      options_.on_checkpoint(absl::OkStatus(), checkpoint_failures_in_a_row_);
    }
    checkpoint_failures_in_a_row_ = 0;
    return;
  }
  int64_t n = ++checkpoint_failures_in_a_row_;
  while (n % 10 == 0) n /= 10;
  if (n == 1 && options_.on_checkpoint) {
    options_.on_checkpoint(SqliteError(rc, db, "storage: WAL checkpoint"),
                           checkpoint_failures_in_a_row_);
  }
}

void Writer::RunGroup(std::deque<Item>& group) {
  const int64_t cpu_start = ThreadCpuNs();
  std::vector<absl::Status> results(group.size());
  absl::Status txn = ctx_.db().Exec("BEGIN IMMEDIATE", "storage: begin write transaction");
  int64_t failed_commits = 0;
  if (txn.ok()) {
    for (size_t i = 0; i < group.size() && txn.ok(); ++i) {
      absl::Status s = ctx_.db().Exec("SAVEPOINT op", "storage: savepoint");
      if (s.ok()) s = group[i].op(ctx_);
      if (s.ok()) {
        s = ctx_.db().Exec("RELEASE op", "storage: release savepoint");
      } else if (sqlite3_get_autocommit(ctx_.db().get()) != 0) {
        // SQLite rolled the whole transaction back itself (disk full, I/O error): the earlier
        // operations are gone too, and running the rest would autocommit them one by one.
        txn =
            absl::Status(s.code(), absl::StrCat("storage: transaction rolled back: ", s.message()));
        ctx_.ForgetTagIds();
        failed_commits = 1;
        break;
      } else {
        // Undo this operation only; the rest of the group still commits.
        (void)ctx_.db().Exec("ROLLBACK TO op; RELEASE op", "storage: rollback savepoint");
        ctx_.ForgetTagIds();
      }
      results[i] = std::move(s);
    }
    if (txn.ok()) {
      txn = ctx_.db().Exec("COMMIT", "storage: commit");
      if (!txn.ok()) {
        (void)ctx_.db().Exec("ROLLBACK", "storage: rollback after failed commit");
        ctx_.ForgetTagIds();
        failed_commits = 1;
      }
    }
  }
  {
    absl::MutexLock lock(&mu_);
    stats_.operations += static_cast<int64_t>(group.size());
    stats_.transactions += txn.ok() ? 1 : 0;
    stats_.failed_commits += failed_commits;
    stats_.cpu_ns += ThreadCpuNs() - cpu_start;
  }
  // Acknowledge only now: COMMIT has returned, so every OK below is on disk.
  for (size_t i = 0; i < group.size(); ++i) {
    group[i].done(txn.ok() ? std::move(results[i]) : txn);
  }
}

}  // namespace fmpc::internal
