// SqliteStore: opening, configuration and the historian half. The model / rule-set half is in
// sqlite_rule_sets.cc.
#include "storage/sqlite_store.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <limits>
#include <memory>
#include <optional>
#include <utility>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "storage/internal/group_queue.h"
#include "storage/internal/reader_pool.h"
#include "storage/internal/sample_tail.h"
#include "storage/internal/schema.h"
#include "storage/internal/sqlite.h"
#include "storage/internal/writer.h"

namespace fmpc {

using internal::ReaderPool;
using internal::ScopedReset;
using internal::SqliteDb;
using internal::SqliteStmt;
using internal::WriteContext;
using internal::Writer;

absl::Status SqliteStoreOptions::Validate() const {
  if (path.empty()) return absl::InvalidArgumentError("path: must not be empty");
  if (busy_timeout_ms < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("busy_timeout_ms: must be >= 0, got ", busy_timeout_ms));
  }
  if (reader_connections < 1 || reader_connections > 64) {
    return absl::InvalidArgumentError(
        absl::StrCat("reader_connections: must be in [1, 64], got ", reader_connections));
  }
  if (absl::Status s =
          internal::ValidateQueueBounds(max_queued_samples, max_group_samples, enqueue_timeout);
      !s.ok()) {
    return s;
  }
  if (max_database_bytes < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_database_bytes: must be >= 0, got ", max_database_bytes));
  }
  if (tail_points_per_tag < 0 || tail_points_per_tag > 1'000'000) {
    return absl::InvalidArgumentError(
        absl::StrCat("tail_points_per_tag: must be in [0, 1000000], got ", tail_points_per_tag));
  }
  if (tail_max_tags < 0 || tail_max_tags > 1'000'000) {
    return absl::InvalidArgumentError(
        absl::StrCat("tail_max_tags: must be in [0, 1000000], got ", tail_max_tags));
  }
  if (wal_autocheckpoint_pages < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("wal_autocheckpoint_pages: must be >= 0, got ", wal_autocheckpoint_pages));
  }
  return absl::OkStatus();
}

namespace {

// Rewrites "database is locked" at open into an error that tells the operator what to do.
absl::Status ExplainOpenError(absl::Status s, const SqliteStoreOptions& options) {
  if (absl::IsUnavailable(s)) {
    return absl::UnavailableError(absl::StrCat(
        "database '", options.path, "': locked by another connection or process (still busy after ",
        options.busy_timeout_ms, " ms; only fmpc-server may write this file): ", s.message()));
  }
  if (absl::StrContains(s.message(), options.path)) return s;
  if (absl::IsPermissionDenied(s)) {
    return absl::PermissionDeniedError(
        absl::StrCat("database '", options.path,
                     "': read-only (the server needs write access to the file and its directory): ",
                     s.message()));
  }
  return absl::Status(s.code(), absl::StrCat("database '", options.path, "': ", s.message()));
}

absl::StatusOr<int> TakeLockFile(const std::string& db_path) {
  const std::string lock_path = db_path + ".lock";
  // Read-only is enough for flock, so a read-only lock file does not mask the database check.
  const int fd = ::open(lock_path.c_str(), O_RDONLY | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) {
    const int err = errno;
    if (err == EACCES || err == EROFS || err == EPERM) {
      return absl::PermissionDeniedError(absl::StrCat("database '", db_path,
                                                      "': read-only (cannot create lock file '",
                                                      lock_path, "': ", std::strerror(err), ")"));
    }
    return absl::FailedPreconditionError(absl::StrCat(
        "database '", db_path, "': cannot open lock file '", lock_path, "': ", std::strerror(err)));
  }
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    ::close(fd);
    return absl::FailedPreconditionError(absl::StrCat(
        "database '", db_path, "': already open for writing by another fmpc store (lock file '",
        lock_path, "' is held); only one server may own the file"));
  }
  return fd;
}

absl::Status Configure(SqliteDb& db, const SqliteStoreOptions& options) {
  if (sqlite3_db_readonly(db.get(), "main") == 1) {
    return absl::PermissionDeniedError(absl::StrCat(
        "database '", options.path, "': file is read-only (the server needs write access)"));
  }
  // journal_mode returns the mode in force: anything but "wal" (e.g. a read-only directory that
  // cannot hold the -wal file) is refused rather than silently running without WAL.
  FMPC_ASSIGN_OR_RETURN(SqliteStmt mode, db.Prepare("PRAGMA journal_mode = WAL"));
  FMPC_ASSIGN_OR_RETURN(bool row, mode.Step());
  const std::string got = row ? mode.ColumnText(0) : std::string();
  mode.Reset();
  if (got != "wal") {
    return absl::FailedPreconditionError(absl::StrCat(
        "database '", options.path, "': cannot switch to WAL mode (journal_mode is '", got, "')"));
  }
  if (options.max_database_bytes > 0) {
    FMPC_ASSIGN_OR_RETURN(const int64_t page_size, db.QueryInt64("PRAGMA page_size"));
    const int64_t pages = std::max<int64_t>(1, options.max_database_bytes / page_size);
    FMPC_RETURN_IF_ERROR(
        db.Exec(absl::StrCat("PRAGMA max_page_count = ", pages), "database: max_page_count"));
  }
  // The writer's page cache holds the interior pages of every tag's insertion point.
  FMPC_RETURN_IF_ERROR(db.Exec("PRAGMA cache_size = -65536", "database: cache size"));
  const char* sync =
      options.synchronous == SqliteStoreOptions::Synchronous::kFull ? "FULL" : "NORMAL";
  FMPC_RETURN_IF_ERROR(db.Exec(
      absl::StrCat(
          "PRAGMA synchronous = ", sync,
          "; PRAGMA foreign_keys = ON;"
          " PRAGMA journal_size_limit = 67108864;"  // Truncate the WAL to 64 MiB after checkpoints.
          " PRAGMA wal_autocheckpoint = ",
          options.wal_autocheckpoint_pages, ";"),
      "database: configure"));
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<std::unique_ptr<SqliteStore>> SqliteStore::Open(const SqliteStoreOptions& options) {
  FMPC_RETURN_IF_ERROR(options.Validate());
  if (!options.create_if_missing && ::access(options.path.c_str(), F_OK) != 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("database '", options.path, "': does not exist (create_if_missing is off)"));
  }
  FMPC_ASSIGN_OR_RETURN(const int lock_fd, TakeLockFile(options.path));
  auto fail = [lock_fd, &options](absl::Status s) {
    ::close(lock_fd);
    return ExplainOpenError(std::move(s), options);
  };
  absl::StatusOr<SqliteDb> db = SqliteDb::Open(
      options.path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, options.busy_timeout_ms);
  if (!db.ok()) return fail(db.status());
  if (absl::Status s = Configure(*db, options); !s.ok()) return fail(s);
  if (absl::Status s = internal::MigrateSchema(*db); !s.ok()) return fail(s);
  absl::StatusOr<std::unique_ptr<ReaderPool>> readers =
      ReaderPool::Open(options.path, options.reader_connections, options.busy_timeout_ms);
  if (!readers.ok()) return fail(readers.status());
  internal::WriterOptions writer_options;
  writer_options.queue = {options.max_queued_samples, options.max_group_samples,
                          options.enqueue_timeout};
  writer_options.checkpoint_pages = options.wal_autocheckpoint_pages;
  writer_options.on_checkpoint = options.on_checkpoint;
  auto writer = std::make_unique<Writer>(*std::move(db), writer_options);
  std::unique_ptr<internal::SampleTail> tail;
  if (options.tail_points_per_tag > 0 && options.tail_max_tags > 0) {
    tail =
        std::make_unique<internal::SampleTail>(options.tail_points_per_tag, options.tail_max_tags);
  }
  return std::unique_ptr<SqliteStore>(new SqliteStore(options.path, lock_fd, std::move(writer),
                                                      *std::move(readers), std::move(tail)));
}

SqliteStore::SqliteStore(std::string path, int lock_fd, std::unique_ptr<Writer> writer,
                         std::unique_ptr<ReaderPool> readers,
                         std::unique_ptr<internal::SampleTail> tail)
    : path_(std::move(path)),
      lock_fd_(lock_fd),
      writer_(std::move(writer)),
      readers_(std::move(readers)),
      tail_(std::move(tail)) {}

SqliteStore::~SqliteStore() {
  readers_.reset();
  writer_.reset();  // Commits what is queued; the last connection to close runs the checkpoint.
  ::close(lock_fd_);
}

StoreStats SqliteStore::stats() const {
  const internal::WriterStats w = writer_->stats();
  StoreStats stats{w.transactions, w.operations,         w.failed_commits,
                   w.checkpoints,  w.failed_checkpoints, w.cpu_ns};
  if (tail_ != nullptr) {
    stats.tail_tags = tail_->tracked_tags();
    stats.tail_answers = tail_->answered();
  }
  return stats;
}

// ---------------------------------------------------------------------------------------------
// Ingest

namespace {

// Validated work for the writer: invalid samples are already counted and removed.
struct PendingIngest {
  std::vector<SampleBatch> batches;
  IngestResult result;
  int64_t valid_samples = 0;
};

constexpr std::string_view kReplaceSample =
    "UPDATE samples SET value = ?3, quality = ?4 WHERE tag_id = ?1 AND ts_us = ?2";

// Rows per multi-row INSERT: one statement step per chunk instead of per sample (the step, not
// the B-tree, dominates the cost of small rows). A batch is cut into chunks of 64, then 16, 4 and
// 1 rows for the tail. 4 parameters per row, well under SQLite's limit.
constexpr std::array<int, 4> kChunkRows = {64, 16, 4, 1};

// The two INSERT forms of a chunk: plain (fails whole, undoing itself, if any key exists) and
// skipping existing keys. SQLite checks each row's key before inserting it in the second form, a
// second B-tree search per row (about 30 % more insert time here), so new keys — nearly every
// sample of a historian — go in with the plain form, and a chunk that meets an existing key is
// applied again with the second.
enum class InsertForm { kPlain, kSkipExisting };

// The INSERT text for `rows` rows (one of kChunkRows).
std::string_view ChunkInsertSql(int rows, InsertForm form) {
  using Texts = std::array<std::array<std::string, kChunkRows.size()>, 2>;
  static const Texts* const texts = [] {
    auto* out = new Texts();
    for (size_t k = 0; k < kChunkRows.size(); ++k) {
      std::string text = "INSERT INTO samples(tag_id, ts_us, value, quality) VALUES ";
      for (int r = 0; r < kChunkRows[k]; ++r) {
        absl::StrAppend(&text, r == 0 ? "" : ", ", "(?", 4 * r + 1, ", ?", 4 * r + 2, ", ?",
                        4 * r + 3, ", ?", 4 * r + 4, ")");
      }
      (*out)[0][k] = text;
      absl::StrAppend(&text, " ON CONFLICT(tag_id, ts_us) DO NOTHING");
      (*out)[1][k] = std::move(text);
    }
    return out;
  }();
  const auto& of_form = (*texts)[form == InsertForm::kPlain ? 0 : 1];
  for (size_t k = 0; k < kChunkRows.size(); ++k) {
    if (kChunkRows[k] == rows) return of_form[k];
  }
  return of_form.back();  // Not reached: callers pass a kChunkRows value.
}

absl::Status BindSampleAt(SqliteStmt& stmt, int first, int64_t tag_id, const HistorianSample& s) {
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(first, tag_id));
  FMPC_RETURN_IF_ERROR(stmt.BindInt64(first + 1, s.timestamp_us));
  // NaN (BAD samples only) binds as NULL and reads back as NaN.
  FMPC_RETURN_IF_ERROR(stmt.BindDouble(first + 2, s.value));
  return stmt.BindInt64(first + 3, static_cast<int64_t>(s.quality));
}

// Runs one INSERT of samples[begin, begin + count).
absl::Status InsertChunk(WriteContext& ctx, const SampleBatch& batch, size_t begin, int count,
                         const std::vector<int64_t>& tag_ids, InsertForm form) {
  FMPC_ASSIGN_OR_RETURN(SqliteStmt * insert, ctx.Stmt(ChunkInsertSql(count, form)));
  ScopedReset reset(*insert);
  for (int r = 0; r < count; ++r) {
    const size_t i = begin + static_cast<size_t>(r);
    FMPC_RETURN_IF_ERROR(BindSampleAt(*insert, 4 * r + 1, tag_ids[i], batch.samples[i]));
  }
  return insert->Run();
}

// Applies samples[begin, begin + count). The counts follow from the number of rows inserted:
// every skipped row met an existing key (stored before, or earlier in this same chunk). Under
// kReplace those rows are then overwritten in sample order, so the last occurrence of a key
// wins, exactly as one-by-one application would. `*met_existing` turns on at the first chunk
// that meets a stored key, after which the batch skips the plain form (a batch sent again
// would otherwise pay for every chunk twice).
absl::Status ApplyRows(WriteContext& ctx, const SampleBatch& batch, size_t begin, int count,
                       const std::vector<int64_t>& tag_ids, bool* met_existing,
                       IngestResult& result) {
  if (!*met_existing) {
    absl::Status plain = InsertChunk(ctx, batch, begin, count, tag_ids, InsertForm::kPlain);
    if (plain.ok()) {
      result.accepted += count;
      return absl::OkStatus();
    }
    // A key exists: the statement undid itself (ON CONFLICT ABORT); anything else is an error.
    if (!absl::IsAlreadyExists(plain)) return plain;
    *met_existing = true;
  }
  FMPC_RETURN_IF_ERROR(InsertChunk(ctx, batch, begin, count, tag_ids, InsertForm::kSkipExisting));
  const int inserted = sqlite3_changes(ctx.db().get());
  result.accepted += inserted;
  const int existing = count - inserted;
  if (existing == 0) return absl::OkStatus();
  if (batch.duplicate_policy == DuplicatePolicy::kKeepFirst) {
    result.kept_first_skipped += existing;
    return absl::OkStatus();
  }
  result.replaced += existing;
  FMPC_ASSIGN_OR_RETURN(SqliteStmt * replace, ctx.Stmt(kReplaceSample));
  for (int r = 0; r < count; ++r) {
    const size_t i = begin + static_cast<size_t>(r);
    ScopedReset reset(*replace);
    FMPC_RETURN_IF_ERROR(BindSampleAt(*replace, 1, tag_ids[i], batch.samples[i]));
    FMPC_RETURN_IF_ERROR(replace->Run());
  }
  return absl::OkStatus();
}

// Runs on the writer thread inside the group's transaction.
absl::Status ApplyIngest(WriteContext& ctx, PendingIngest& pending) {
  const int64_t now_us = absl::ToUnixMicros(absl::Now());
  std::vector<int64_t> tag_ids;
  for (const SampleBatch& batch : pending.batches) {
    const size_t n = batch.samples.size();
    tag_ids.resize(n);
    for (size_t i = 0; i < n; ++i) {
      // Batches are sorted by tag: look the id up once per run of equal tags.
      if (i > 0 && batch.samples[i].tag == batch.samples[i - 1].tag) {
        tag_ids[i] = tag_ids[i - 1];
        continue;
      }
      FMPC_ASSIGN_OR_RETURN(tag_ids[i], ctx.TagId(batch.samples[i].tag, now_us));
    }
    size_t i = 0;
    bool met_existing = false;
    for (const int rows : kChunkRows) {
      for (; i + static_cast<size_t>(rows) <= n; i += static_cast<size_t>(rows)) {
        FMPC_RETURN_IF_ERROR(
            ApplyRows(ctx, batch, i, rows, tag_ids, &met_existing, pending.result));
      }
    }
  }
  return absl::OkStatus();
}

std::shared_ptr<PendingIngest> PrepareIngest(std::vector<SampleBatch> batches) {
  auto pending = std::make_shared<PendingIngest>();
  pending->result = PrepareBatches(batches);
  pending->batches = std::move(batches);
  for (const SampleBatch& b : pending->batches) {
    pending->valid_samples += static_cast<int64_t>(b.samples.size());
  }
  return pending;
}

// Queues the write; `done` runs on the writer thread after COMMIT. The tail takes the samples
// there, in commit order and before the acknowledgement, so reads it answers see every
// acknowledged sample.
void SubmitIngest(Writer& writer, internal::SampleTail* tail,
                  const std::shared_ptr<PendingIngest>& pending, absl::Duration wait,
                  std::function<void(absl::StatusOr<IngestResult>)> done) {
  const int64_t weight = pending->valid_samples;
  writer.Submit([pending](WriteContext& ctx) { return ApplyIngest(ctx, *pending); }, weight, wait,
                [pending, tail, done = std::move(done)](absl::Status s) {
                  if (!s.ok()) {
                    done(std::move(s));
                    return;
                  }
                  if (tail != nullptr) tail->Apply(pending->batches);
                  done(std::move(pending->result));
                });
}

}  // namespace

void SqliteStore::IngestAsync(std::vector<SampleBatch> batches,
                              std::function<void(absl::StatusOr<IngestResult>)> done) {
  std::shared_ptr<PendingIngest> pending = PrepareIngest(std::move(batches));
  if (pending->valid_samples == 0) {
    done(std::move(pending->result));  // Nothing to write: no need to wait for a commit.
    return;
  }
  SubmitIngest(*writer_, tail_.get(), pending, absl::ZeroDuration(), std::move(done));
}

absl::StatusOr<IngestResult> SqliteStore::Ingest(std::vector<SampleBatch> batches) {
  std::shared_ptr<PendingIngest> pending = PrepareIngest(std::move(batches));
  if (pending->valid_samples == 0) return std::move(pending->result);
  return AwaitIngest([&](std::function<void(absl::StatusOr<IngestResult>)> done) {
    SubmitIngest(*writer_, tail_.get(), pending, writer_->enqueue_timeout(), std::move(done));
  });
}

absl::Status SqliteStore::SetTagUnit(std::string_view tag, std::string_view unit) {
  FMPC_RETURN_IF_ERROR(ValidateTag(tag));
  return writer_->Run(
      [tag = std::string(tag), unit = std::string(unit)](WriteContext& ctx) {
        return ctx.SetTagUnit(tag, unit, absl::ToUnixMicros(absl::Now()));
      },
      1);
}

// ---------------------------------------------------------------------------------------------
// Reads

namespace {

// Fixed SQL texts (never built from input): order × BAD filter.
std::string_view QuerySql(SampleOrder order, bool exclude_bad) {
  static constexpr std::string_view kSql[2][2] = {
      {"SELECT ts_us, value, quality FROM samples WHERE tag_id = ?1 AND ts_us >= ?2 AND "
       "ts_us < ?3 ORDER BY ts_us ASC LIMIT ?4",
       "SELECT ts_us, value, quality FROM samples WHERE tag_id = ?1 AND ts_us >= ?2 AND "
       "ts_us < ?3 AND quality <> 2 ORDER BY ts_us ASC LIMIT ?4"},
      {"SELECT ts_us, value, quality FROM samples WHERE tag_id = ?1 AND ts_us >= ?2 AND "
       "ts_us < ?3 ORDER BY ts_us DESC LIMIT ?4",
       "SELECT ts_us, value, quality FROM samples WHERE tag_id = ?1 AND ts_us >= ?2 AND "
       "ts_us < ?3 AND quality <> 2 ORDER BY ts_us DESC LIMIT ?4"}};
  return kSql[order == SampleOrder::kDescending ? 1 : 0][exclude_bad ? 1 : 0];
}

absl::StatusOr<TagSeries> ReadSeries(internal::ReaderConnection& conn, const SampleQuery& q,
                                     size_t index) {
  TagSeries series;
  series.tag = q.tags[index];
  FMPC_ASSIGN_OR_RETURN(SqliteStmt * find, conn.Stmt("SELECT id FROM tags WHERE name = ?1"));
  int64_t tag_id = 0;
  {
    ScopedReset reset(*find);
    FMPC_RETURN_IF_ERROR(find->BindText(1, series.tag));
    FMPC_ASSIGN_OR_RETURN(const bool found, find->Step());
    if (!found) {
      return absl::NotFoundError(absl::StrCat("tags[", index, "]: unknown tag '", series.tag, "'"));
    }
    tag_id = find->ColumnInt64(0);
  }
  const int64_t limit = q.limit == 0 ? kDefaultQueryLimit : q.limit;
  FMPC_ASSIGN_OR_RETURN(SqliteStmt * select, conn.Stmt(QuerySql(q.order, q.exclude_bad)));
  ScopedReset reset(*select);
  FMPC_RETURN_IF_ERROR(select->BindInt64(1, tag_id));
  FMPC_RETURN_IF_ERROR(select->BindInt64(2, q.from_us));
  FMPC_RETURN_IF_ERROR(
      select->BindInt64(3, q.to_us == 0 ? std::numeric_limits<int64_t>::max() : q.to_us));
  FMPC_RETURN_IF_ERROR(select->BindInt64(4, limit + 1));  // One extra row detects truncation.
  for (;;) {
    FMPC_ASSIGN_OR_RETURN(const bool row, select->Step());
    if (!row) break;
    const StoredPoint point{select->ColumnInt64(0), select->ColumnDouble(1),
                            static_cast<Quality>(select->ColumnInt64(2))};
    if (!AppendQueryPoint(q, point, series)) break;
  }
  return series;
}

}  // namespace

absl::StatusOr<std::vector<TagSeries>> SqliteStore::Query(const SampleQuery& query) {
  FMPC_RETURN_IF_ERROR(ValidateQuery(query));
  if (tail_ != nullptr) {
    if (std::optional<std::vector<TagSeries>> answer = tail_->TryAnswer(query)) return *answer;
  }
  absl::StatusOr<std::vector<TagSeries>> out = QueryFile(query);
  // Every tag exists (the read succeeded): from now on memory can answer for it.
  if (out.ok() && tail_ != nullptr) LoadTail(query.tags);
  return out;
}

void SqliteStore::LoadTail(const std::vector<std::string>& tags) {
  for (const std::string& tag : tags) {
    if (!tail_->BeginLoad(tag)) continue;
    // A read begun after BeginLoad: it sees every commit the tail was not told of.
    SampleQuery newest;
    newest.tags = {tag};
    newest.limit = tail_->points_per_tag();
    newest.order = SampleOrder::kDescending;
    absl::StatusOr<std::vector<TagSeries>> read = QueryFile(newest);
    if (!read.ok()) {
      tail_->AbandonLoad(tag);
      continue;
    }
    TagSeries& series = read->front();
    std::reverse(series.points.begin(), series.points.end());
    tail_->FinishLoad(tag, std::move(series.points), !series.truncated);
  }
}

absl::StatusOr<std::vector<TagSeries>> SqliteStore::QueryFile(const SampleQuery& query) {
  ReaderPool::Lease conn = readers_->Acquire();
  // One read transaction: every tag is read from the same snapshot.
  FMPC_RETURN_IF_ERROR(conn->db.Exec("BEGIN", "query: begin read"));
  std::vector<TagSeries> out;
  absl::Status status;
  for (size_t i = 0; i < query.tags.size() && status.ok(); ++i) {
    absl::StatusOr<TagSeries> series = ReadSeries(*conn, query, i);
    if (series.ok()) {
      out.push_back(*std::move(series));
    } else {
      status = series.status();
    }
  }
  (void)conn->db.Exec("COMMIT", "query: end read");
  if (!status.ok()) return status;
  return out;
}

absl::StatusOr<std::vector<TagInfo>> SqliteStore::ListTags(std::string_view prefix) {
  ReaderPool::Lease conn = readers_->Acquire();
  FMPC_ASSIGN_OR_RETURN(
      SqliteStmt * stmt,
      conn->Stmt("SELECT name, unit, created_us,"
                 " (SELECT ts_us FROM samples WHERE tag_id = tags.id ORDER BY ts_us ASC LIMIT 1),"
                 " (SELECT ts_us FROM samples WHERE tag_id = tags.id ORDER BY ts_us DESC LIMIT 1)"
                 " FROM tags WHERE substr(name, 1, length(?1)) = ?1 ORDER BY name"));
  ScopedReset reset(*stmt);
  FMPC_RETURN_IF_ERROR(stmt->BindText(1, prefix));
  std::vector<TagInfo> out;
  for (;;) {
    FMPC_ASSIGN_OR_RETURN(const bool row, stmt->Step());
    if (!row) break;
    out.push_back(TagInfo{stmt->ColumnText(0), stmt->ColumnText(1), stmt->ColumnInt64(2),
                          stmt->ColumnInt64(3), stmt->ColumnInt64(4)});
  }
  return out;
}

absl::StatusOr<std::string> SqliteStore::IntegrityCheck() {
  ReaderPool::Lease conn = readers_->Acquire();
  FMPC_ASSIGN_OR_RETURN(SqliteStmt stmt, conn->db.Prepare("PRAGMA integrity_check"));
  std::string answer;
  for (;;) {
    FMPC_ASSIGN_OR_RETURN(const bool row, stmt.Step());
    if (!row) break;
    if (!answer.empty()) answer += "\n";
    answer += stmt.ColumnText(0);
  }
  return answer;
}

absl::Status SqliteStore::BackupTo(const std::string& dest_path) {
  if (::access(dest_path.c_str(), F_OK) == 0) {
    return absl::AlreadyExistsError(
        absl::StrCat("dest_path: '", dest_path, "' exists; a backup never overwrites a file"));
  }
  FMPC_ASSIGN_OR_RETURN(SqliteDb dest,
                        SqliteDb::Open(dest_path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE,
                                       /*busy_timeout_ms=*/0));
  ReaderPool::Lease conn = readers_->Acquire();
  sqlite3_backup* backup = sqlite3_backup_init(dest.get(), "main", conn->db.get(), "main");
  if (backup == nullptr) {
    return dest.LastError(sqlite3_errcode(dest.get()),
                          absl::StrCat("backup to '", dest_path, "': init"));
  }
  // One step copies every page inside one read transaction on the source: a single snapshot.
  const int step = sqlite3_backup_step(backup, -1);
  const int finish = sqlite3_backup_finish(backup);
  if (step != SQLITE_DONE) {
    return internal::SqliteError(step, nullptr, absl::StrCat("backup to '", dest_path, "'"));
  }
  if (finish != SQLITE_OK) {
    return dest.LastError(finish, absl::StrCat("backup to '", dest_path, "': finish"));
  }
  return absl::OkStatus();
}

absl::StatusOr<int64_t> SqliteStore::SchemaVersion() {
  ReaderPool::Lease conn = readers_->Acquire();
  return conn->db.QueryInt64("PRAGMA user_version");
}

}  // namespace fmpc
