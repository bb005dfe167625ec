#include "storage/postgres/internal/pg_samples.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "absl/time/clock.h"
#include "core/base/status_macros.h"
#include "storage/postgres/internal/pg_schema.h"

namespace fmpc::internal {
namespace {

// Array literals ('{1,2,NULL}') bound as one text parameter each: a batch is one statement and
// one round trip whatever its size.
std::string IntArray(const std::vector<int64_t>& values) {
  std::string out = "{";
  for (size_t i = 0; i < values.size(); ++i) absl::StrAppend(&out, i ? "," : "", values[i]);
  return out + "}";
}

std::string FloatArray(const std::vector<double>& values) {
  std::string out = "{";
  for (size_t i = 0; i < values.size(); ++i) {
    const PgParam p = PgFloat(values[i]);
    absl::StrAppend(&out, i ? "," : "", p.null ? "NULL" : p.value);
  }
  return out + "}";
}

// Every element quoted, with '"' and '\' escaped: tag names may hold any printable character.
std::string TextArray(const std::vector<std::string>& values) {
  std::string out = "{";
  for (size_t i = 0; i < values.size(); ++i) {
    out += i ? ",\"" : "\"";
    for (char c : values[i]) {
      if (c == '"' || c == '\\') out += '\\';
      out += c;
    }
    out += '"';
  }
  return out + "}";
}

constexpr std::string_view kInsertNewRows =
    "INSERT INTO samples(tag_id, ts_us, value, quality)"
    " SELECT * FROM unnest($1::bigint[], $2::bigint[], $3::float8[], $4::smallint[])"
    " ON CONFLICT (tag_id, ts_us) DO NOTHING";
// The rows the insert skipped, overwritten (a partitioned table cannot tell inserted from
// updated rows in one upsert's RETURNING, so new keys go first and existing ones after).
constexpr std::string_view kOverwriteRows =
    "UPDATE samples s SET value = u.value, quality = u.quality"
    " FROM unnest($1::bigint[], $2::bigint[], $3::float8[], $4::smallint[])"
    " AS u(tag_id, ts_us, value, quality)"
    " WHERE s.tag_id = u.tag_id AND s.ts_us = u.ts_us";

}  // namespace

PendingIngest::PendingIngest(std::vector<SampleBatch> input) : batches(std::move(input)) {
  prepared = PrepareBatches(batches);
  for (const SampleBatch& b : batches) valid_samples += static_cast<int64_t>(b.samples.size());
}

std::vector<int64_t> PgSamples::MissingPartitions(const PendingIngest& ingest) const {
  std::set<int64_t> needed;
  for (const SampleBatch& b : ingest.batches) {
    for (const HistorianSample& s : b.samples) needed.insert(s.timestamp_us / partition_us_);
  }
  std::vector<int64_t> missing;
  absl::MutexLock lock(&mu_);
  for (int64_t p : needed) {
    if (!partitions_.contains(p)) missing.push_back(p);
  }
  return missing;
}

absl::Status PgSamples::CreatePartitions(PgConn& conn, const std::vector<int64_t>& partitions) {
  // Replicas creating the same partition at once would collide in the catalog even with
  // IF NOT EXISTS; the lock orders them.
  // DDL on a partition locks the whole samples table; a bounded wait fails this ingest (it can
  // be sent again) instead of queueing every read and write behind a long statement.
  FMPC_RETURN_IF_ERROR(conn.Exec("SET LOCAL lock_timeout = '5s'", "samples: lock timeout"));
  FMPC_RETURN_IF_ERROR(conn.Query("SELECT pg_advisory_xact_lock($1, $2)",
                                  {PgInt(kPgLockSpace), PgInt(kPgPartitionLock)},
                                  "samples: lock partitions")
                           .status());
  for (const int64_t partition : partitions) {
    // DDL takes no parameters; the text holds only integers of ours.
    const int64_t lower_us = partition * partition_us_;
    const int64_t upper_us = lower_us + partition_us_;
    FMPC_RETURN_IF_ERROR(conn.Exec(
        absl::StrCat("CREATE TABLE IF NOT EXISTS samples_p", partition,
                     " PARTITION OF samples FOR VALUES FROM (", lower_us, ") TO (", upper_us, ")"),
        "samples: create partition"));
  }
  return absl::OkStatus();
}

void PgSamples::MarkPartitions(const std::vector<int64_t>& partitions) {
  absl::MutexLock lock(&mu_);
  partitions_.insert(partitions.begin(), partitions.end());
}

absl::StatusOr<std::vector<int64_t>> PgSamples::TagIds(PgConn& conn, PendingIngest& ingest,
                                                       const SampleBatch& batch) {
  std::vector<int64_t> ids(batch.samples.size(), 0);
  std::vector<std::string> unknown;
  {
    absl::MutexLock lock(&mu_);
    for (size_t i = 0; i < batch.samples.size(); ++i) {
      const std::string& tag = batch.samples[i].tag;
      if (i > 0 && tag == batch.samples[i - 1].tag) continue;  // sorted: one lookup per run
      auto it = tag_ids_.find(tag);
      if (it == tag_ids_.end()) unknown.push_back(tag);
    }
  }
  absl::flat_hash_map<std::string, int64_t> found;
  if (!unknown.empty()) {
    const std::string names = TextArray(unknown);
    FMPC_RETURN_IF_ERROR(
        conn.Query("INSERT INTO tags(name, unit, created_us) SELECT unnest($1::text[]),"
                   " '', $2 ON CONFLICT (name) DO NOTHING",
                   {PgParam{names}, PgInt(absl::ToUnixMicros(absl::Now()))}, "samples: new tags")
            .status());
    FMPC_ASSIGN_OR_RETURN(PgResult r,
                          conn.Query("SELECT name, id FROM tags WHERE name = ANY($1::text[])",
                                     {PgParam{names}}, "samples: tag ids"));
    for (int row = 0; row < r.rows(); ++row) {
      found.emplace(r.Text(row, 0), r.Int(row, 1));
      ingest.tag_ids.emplace_back(r.Text(row, 0), r.Int(row, 1));
    }
  }
  absl::MutexLock lock(&mu_);
  for (size_t i = 0; i < batch.samples.size(); ++i) {
    const std::string& tag = batch.samples[i].tag;
    auto cached = tag_ids_.find(tag);
    if (cached != tag_ids_.end()) {
      ids[i] = cached->second;
      continue;
    }
    auto stored = found.find(tag);
    if (stored == found.end()) {
      return absl::InternalError(absl::StrCat("samples: tag '", tag, "' was not read back"));
    }
    ids[i] = stored->second;
  }
  return ids;
}

absl::Status PgSamples::ApplyBatch(PgConn& conn, const SampleBatch& batch,
                                   const std::vector<int64_t>& tag_ids, IngestResult& result) {
  // Equal keys of one batch are adjacent (sorted, stable): one row per key, the last under
  // kReplace and the first under kKeepFirst, the others counted as one-by-one application would.
  const bool replace = batch.duplicate_policy == DuplicatePolicy::kReplace;
  std::vector<int64_t> ids, times, qualities;
  std::vector<double> values;
  const size_t n = batch.samples.size();
  for (size_t i = 0; i < n;) {
    size_t j = i + 1;
    while (j < n && tag_ids[j] == tag_ids[i] &&
           batch.samples[j].timestamp_us == batch.samples[i].timestamp_us) {
      ++j;
    }
    const HistorianSample& s = batch.samples[replace ? j - 1 : i];
    ids.push_back(tag_ids[i]);
    times.push_back(s.timestamp_us);
    values.push_back(s.value);
    qualities.push_back(static_cast<int64_t>(s.quality));
    (replace ? result.replaced : result.kept_first_skipped) += static_cast<int64_t>(j - i - 1);
    i = j;
  }
  const std::vector<PgParam> params = {PgParam{IntArray(ids)}, PgParam{IntArray(times)},
                                       PgParam{FloatArray(values)}, PgParam{IntArray(qualities)}};
  const auto rows = static_cast<int64_t>(ids.size());
  FMPC_ASSIGN_OR_RETURN(PgResult inserted, conn.Query(kInsertNewRows, params, "samples: insert"));
  result.accepted += inserted.Affected();
  const int64_t existing = rows - inserted.Affected();
  if (existing == 0) return absl::OkStatus();
  if (!replace) {
    result.kept_first_skipped += existing;
    return absl::OkStatus();
  }
  result.replaced += existing;
  // Overwrites the rows just inserted too, with the same values: cheaper than a second list.
  return conn.Query(kOverwriteRows, params, "samples: replace").status();
}

absl::Status PgSamples::Apply(PgConn& conn, PendingIngest& ingest) {
  ingest.result = ingest.prepared;
  ingest.tag_ids.clear();
  for (const SampleBatch& batch : ingest.batches) {
    if (batch.samples.empty()) continue;
    FMPC_ASSIGN_OR_RETURN(std::vector<int64_t> ids, TagIds(conn, ingest, batch));
    absl::Status applied = ApplyBatch(conn, batch, ids, ingest.result);
    if (!applied.ok() && absl::StrContains(applied.message(), "no partition")) {
      // A partition this process saw made is gone (another replica's retention): the next
      // ingest into that range makes it again.
      absl::MutexLock lock(&mu_);
      partitions_.clear();
    }
    FMPC_RETURN_IF_ERROR(applied);
  }
  return absl::OkStatus();
}

void PgSamples::Committed(const PendingIngest& ingest) {
  absl::MutexLock lock(&mu_);
  for (const auto& [tag, id] : ingest.tag_ids) tag_ids_.emplace(tag, id);
}

absl::StatusOr<int64_t> PgSamples::DropExpired(PgConn& conn, int retention_days) {
  constexpr int64_t kDayUs = 86'400'000'000;
  const int64_t cutoff_us = absl::ToUnixMicros(absl::Now()) - retention_days * kDayUs;
  FMPC_RETURN_IF_ERROR(conn.Exec("SET LOCAL lock_timeout = '5s'", "retention: lock timeout"));
  FMPC_RETURN_IF_ERROR(conn.Query("SELECT pg_advisory_xact_lock($1, $2)",
                                  {PgInt(kPgLockSpace), PgInt(kPgPartitionLock)},
                                  "retention: lock partitions")
                           .status());
  {
    // Another replica may have dropped some already: forget every expired one, listed or not.
    absl::MutexLock lock(&mu_);
    for (auto it = partitions_.begin(); it != partitions_.end();) {
      it = (*it + 1) * partition_us_ <= cutoff_us ? partitions_.erase(it) : std::next(it);
    }
  }
  FMPC_ASSIGN_OR_RETURN(PgResult r,
                        conn.Query("SELECT c.relname FROM pg_inherits i JOIN pg_class c ON c.oid ="
                                   " i.inhrelid WHERE i.inhparent = 'samples'::regclass",
                                   {}, "retention: list partitions"));
  int64_t dropped = 0;
  for (int row = 0; row < r.rows(); ++row) {
    int64_t partition = 0;
    const std::string name = r.Text(row, 0);
    if (!absl::SimpleAtoi(absl::StripPrefix(name, "samples_p"), &partition)) continue;
    if ((partition + 1) * partition_us_ > cutoff_us) continue;
    // The name is rebuilt from the parsed integer, never passed on from the catalog.
    FMPC_RETURN_IF_ERROR(
        conn.Exec(absl::StrCat("DROP TABLE samples_p", partition), "retention: drop"));
    ++dropped;
    absl::MutexLock lock(&mu_);
    partitions_.erase(partition);
  }
  return dropped;
}

absl::StatusOr<std::vector<int64_t>> PgSamples::KnownTagIds(PgConn& conn,
                                                            const std::vector<std::string>& tags) {
  std::vector<int64_t> ids(tags.size(), 0);
  std::vector<std::string> unknown;
  {
    absl::MutexLock lock(&mu_);
    for (size_t i = 0; i < tags.size(); ++i) {
      auto it = tag_ids_.find(tags[i]);
      if (it != tag_ids_.end()) {
        ids[i] = it->second;
      } else {
        unknown.push_back(tags[i]);
      }
    }
  }
  if (unknown.empty()) return ids;
  FMPC_ASSIGN_OR_RETURN(PgResult r,
                        conn.Query("SELECT name, id FROM tags WHERE name = ANY($1::text[])",
                                   {PgParam{TextArray(unknown)}}, "query: find tags"));
  absl::MutexLock lock(&mu_);
  // A read sees committed rows only: these ids stay valid (tags are never deleted).
  for (int row = 0; row < r.rows(); ++row) tag_ids_.emplace(r.Text(row, 0), r.Int(row, 1));
  for (size_t i = 0; i < tags.size(); ++i) {
    auto it = tag_ids_.find(tags[i]);
    if (it == tag_ids_.end()) {
      return absl::NotFoundError(absl::StrCat("tags[", i, "]: unknown tag '", tags[i], "'"));
    }
    ids[i] = it->second;
  }
  return ids;
}

absl::StatusOr<std::vector<TagSeries>> PgSamples::Read(PgConn& conn, const SampleQuery& q) {
  FMPC_ASSIGN_OR_RETURN(const std::vector<int64_t> ids, KnownTagIds(conn, q.tags));
  // Every tag in one statement, so one snapshot and one round trip: the tags' ordinal picks the
  // series, the lateral subquery reads each tag's range through the key.
  static constexpr std::string_view kSql[2][2] = {
      {"SELECT k.i, s.ts_us, s.value, s.quality FROM unnest($1::bigint[]) WITH ORDINALITY AS"
       " k(tag_id, i) CROSS JOIN LATERAL (SELECT ts_us, value, quality FROM samples WHERE"
       " tag_id = k.tag_id AND ts_us >= $2 AND ts_us < $3 ORDER BY ts_us ASC LIMIT $4) s"
       " ORDER BY k.i, s.ts_us ASC",
       "SELECT k.i, s.ts_us, s.value, s.quality FROM unnest($1::bigint[]) WITH ORDINALITY AS"
       " k(tag_id, i) CROSS JOIN LATERAL (SELECT ts_us, value, quality FROM samples WHERE"
       " tag_id = k.tag_id AND ts_us >= $2 AND ts_us < $3 AND quality <> 2 ORDER BY ts_us ASC"
       " LIMIT $4) s ORDER BY k.i, s.ts_us ASC"},
      {"SELECT k.i, s.ts_us, s.value, s.quality FROM unnest($1::bigint[]) WITH ORDINALITY AS"
       " k(tag_id, i) CROSS JOIN LATERAL (SELECT ts_us, value, quality FROM samples WHERE"
       " tag_id = k.tag_id AND ts_us >= $2 AND ts_us < $3 ORDER BY ts_us DESC LIMIT $4) s"
       " ORDER BY k.i, s.ts_us DESC",
       "SELECT k.i, s.ts_us, s.value, s.quality FROM unnest($1::bigint[]) WITH ORDINALITY AS"
       " k(tag_id, i) CROSS JOIN LATERAL (SELECT ts_us, value, quality FROM samples WHERE"
       " tag_id = k.tag_id AND ts_us >= $2 AND ts_us < $3 AND quality <> 2 ORDER BY ts_us DESC"
       " LIMIT $4) s ORDER BY k.i, s.ts_us DESC"}};
  const int64_t limit = q.limit == 0 ? kDefaultQueryLimit : q.limit;
  FMPC_ASSIGN_OR_RETURN(
      PgResult r,
      conn.Query(kSql[q.order == SampleOrder::kDescending ? 1 : 0][q.exclude_bad ? 1 : 0],
                 {PgParam{IntArray(ids)}, PgInt(q.from_us),
                  PgInt(q.to_us == 0 ? std::numeric_limits<int64_t>::max() : q.to_us),
                  PgInt(limit + 1)},  // one extra row per tag detects truncation
                 "query: samples"));
  std::vector<TagSeries> out(q.tags.size());
  for (size_t i = 0; i < q.tags.size(); ++i) out[i].tag = q.tags[i];
  for (int row = 0; row < r.rows(); ++row) {
    const auto index = static_cast<size_t>(r.Int(row, 0) - 1);
    const StoredPoint point{r.Int(row, 1), r.Float(row, 2), static_cast<Quality>(r.Int(row, 3))};
    (void)AppendQueryPoint(q, point, out[index]);
  }
  return out;
}

absl::Status UpsertTagUnit(PgConn& conn, std::string_view tag, std::string_view unit,
                           int64_t now_us) {
  return conn
      .Query(
          "INSERT INTO tags(name, unit, created_us) VALUES($1, $2, $3) ON CONFLICT (name) DO "
          "UPDATE SET unit = excluded.unit WHERE excluded.unit <> ''",
          {PgText(tag), PgText(unit), PgInt(now_us)}, "tags: set unit")
      .status();
}

}  // namespace fmpc::internal
