// Ingest throughput (docs/DESIGN.md §9: >= 500,000 samples/s, batched, durable).
//
//   BM_WriterIngest/<batch>/<producers>/<sync>   through SqliteStore (validation, writer queue,
//       group commit, per-sample duplicate resolution); sync 1 = synchronous=FULL, 0 = NORMAL.
//   BM_RawInsert/<batch>/<without_rowid>/<rows_per_stmt>   one connection, prepared INSERTs,
//       one transaction per batch, synchronous=FULL, the same schema (without_rowid 1) or the
//       same columns in a rowid table with a primary-key index (0).
//
// Every run checks its answer: the rows in the file must equal the samples sent.
// Files go to $FMPC_BENCH_DIR (default /tmp). Not run by ctest.
#include <stdlib.h>

#include <algorithm>
#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "benchmark/benchmark.h"
#include "storage/internal/schema.h"
#include "storage/internal/sqlite.h"
#include "storage/sqlite_store.h"

namespace fmpc {
namespace {

constexpr int kTags = 10;
constexpr int64_t kSamplesPerIteration = 200'000;

std::string BenchFile(const std::string& name) {
  const char* dir = std::getenv("FMPC_BENCH_DIR");
  std::string path = std::string(dir != nullptr ? dir : "/tmp") + "/" + name;
  std::error_code ignored;
  for (const char* suffix : {"", "-wal", "-shm", ".lock"}) {
    std::filesystem::remove(path + suffix, ignored);
  }
  return path;
}

int64_t CountRows(const std::string& path, const char* table) {
  absl::StatusOr<internal::SqliteDb> db =
      internal::SqliteDb::Open(path, SQLITE_OPEN_READONLY, 1000);
  if (!db.ok()) return -1;
  absl::StatusOr<int64_t> n = db->QueryInt64(std::string("SELECT count(*) FROM ") + table);
  return n.ok() ? *n : -1;
}

// A historian-like batch: `rows` timestamps × kTags tags, timestamps from `*next_ts` on.
SampleBatch MakeBatch(int64_t samples, int64_t* next_ts) {
  SampleBatch batch;
  batch.samples.reserve(static_cast<size_t>(samples));
  static const std::vector<std::string> kNames = [] {
    std::vector<std::string> names;
    for (int t = 0; t < kTags; ++t) names.push_back("FIC-" + std::to_string(100 + t) + ".PV");
    return names;
  }();
  while (static_cast<int64_t>(batch.samples.size()) < samples) {
    const int64_t ts = (*next_ts)++;
    for (int t = 0; t < kTags && static_cast<int64_t>(batch.samples.size()) < samples; ++t) {
      batch.samples.push_back(HistorianSample{kNames[static_cast<size_t>(t)], ts * 1000,
                                              static_cast<double>(ts % 1000) + t, Quality::kGood});
    }
  }
  return batch;
}

void BM_WriterIngest(benchmark::State& state) {
  const int64_t batch_size = state.range(0);
  const int producers = static_cast<int>(state.range(1));
  const std::string path = BenchFile("fmpc_bench_writer.db");
  SqliteStoreOptions options;
  options.path = path;
  options.synchronous = state.range(2) == 1 ? SqliteStoreOptions::Synchronous::kFull
                                            : SqliteStoreOptions::Synchronous::kNormal;
  int64_t sent = 0;
  bool failed = false;
  {
    absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(options);
    if (!store.ok()) {
      state.SkipWithError(std::string(store.status().message()).c_str());
      return;
    }
    std::vector<int64_t> next_ts(static_cast<size_t>(producers));
    for (int p = 0; p < producers; ++p) next_ts[static_cast<size_t>(p)] = int64_t{p} << 40;
    for (auto _ : state) {
      // Batches are built outside the timed region: the benchmark measures storage, not the
      // construction of test data.
      state.PauseTiming();
      const int64_t per_producer = kSamplesPerIteration / producers;
      std::vector<std::vector<SampleBatch>> work(static_cast<size_t>(producers));
      for (int p = 0; p < producers; ++p) {
        for (int64_t done = 0; done < per_producer; done += batch_size) {
          work[static_cast<size_t>(p)].push_back(MakeBatch(
              std::min(batch_size, per_producer - done), &next_ts[static_cast<size_t>(p)]));
        }
      }
      state.ResumeTiming();
      std::vector<std::thread> threads;
      std::vector<int64_t> accepted(static_cast<size_t>(producers), 0);
      for (int p = 0; p < producers; ++p) {
        threads.emplace_back([&, p] {
          for (SampleBatch& b : work[static_cast<size_t>(p)]) {
            std::vector<SampleBatch> one;
            one.push_back(std::move(b));
            absl::StatusOr<IngestResult> r = (*store)->Ingest(std::move(one));
            if (r.ok()) accepted[static_cast<size_t>(p)] += r->accepted;
          }
        });
      }
      for (auto& th : threads) th.join();
      for (int p = 0; p < producers; ++p) {
        sent += per_producer;
        if (accepted[static_cast<size_t>(p)] != per_producer) failed = true;
      }
    }
    const StoreStats stats = (*store)->stats();
    state.counters["txns"] = static_cast<double>(stats.transactions);
    // Writer-thread CPU per sample bounds the rate one free core gives the writer.
    state.counters["writer_ns_per_sample"] =
        static_cast<double>(stats.writer_cpu_ns) / static_cast<double>(std::max<int64_t>(1, sent));
    state.counters["ops_per_txn"] = static_cast<double>(stats.operations) /
                                    static_cast<double>(std::max<int64_t>(1, stats.transactions));
  }
  state.SetItemsProcessed(sent);
  if (failed || CountRows(path, "samples") != sent) {
    state.SkipWithError("answer check failed: rows in the file != samples acknowledged");
  }
}

// Raw baseline. rows_per_stmt 1: the textbook prepared single-row INSERT in historian order
// (timestamp-major, tags interleaved). rows_per_stmt 64: multi-row INSERTs over each batch sorted
// by (tag, timestamp) — the writer's two tricks, without its validation, queue and counting.
void BM_RawInsert(benchmark::State& state) {
  const int64_t batch_size = state.range(0);
  const bool without_rowid = state.range(1) == 1;
  const int rows_per_stmt = static_cast<int>(state.range(2));
  const std::string path = BenchFile("fmpc_bench_raw.db");
  int64_t sent = 0;
  {
    absl::StatusOr<internal::SqliteDb> db =
        internal::SqliteDb::Open(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, 5000);
    if (!db.ok() || !db->Exec("PRAGMA journal_mode = WAL; PRAGMA synchronous = FULL; "
                              "PRAGMA wal_autocheckpoint = 4000; PRAGMA cache_size = -65536",
                              "configure")
                         .ok()) {
      state.SkipWithError("cannot open the raw database");
      return;
    }
    absl::Status schema = without_rowid ? internal::MigrateSchema(*db)
                                        : db->Exec(
                                              "CREATE TABLE samples (tag_id INTEGER NOT NULL, "
                                              "ts_us INTEGER NOT NULL, value REAL, quality INTEGER "
                                              "NOT NULL, PRIMARY KEY (tag_id, ts_us))",
                                              "rowid schema");
    std::string sql = "INSERT INTO samples(tag_id, ts_us, value, quality) VALUES (?, ?, ?, ?)";
    for (int r = 1; r < rows_per_stmt; ++r) sql += ", (?, ?, ?, ?)";
    absl::StatusOr<internal::SqliteStmt> insert = db->Prepare(sql);
    if (!schema.ok() || !insert.ok()) {
      state.SkipWithError("cannot prepare the raw schema");
      return;
    }
    struct Row {
      int64_t tag_id, ts_us;
      double value;
    };
    std::vector<Row> rows;
    int64_t ts = 0;
    for (auto _ : state) {
      for (int64_t done = 0; done < kSamplesPerIteration; done += batch_size) {
        state.PauseTiming();
        const int64_t n = std::min(batch_size, kSamplesPerIteration - done);
        rows.clear();
        for (int64_t i = 0; i < n; ++i) {
          if (i % kTags == 0) ++ts;
          rows.push_back(Row{1 + i % kTags, ts * 1000, static_cast<double>(ts % 1000)});
        }
        if (rows_per_stmt > 1) {
          std::stable_sort(rows.begin(), rows.end(),
                           [](const Row& x, const Row& y) { return x.tag_id < y.tag_id; });
        }
        state.ResumeTiming();
        (void)db->Exec("BEGIN IMMEDIATE", "begin");
        size_t i = 0;
        for (; i + static_cast<size_t>(rows_per_stmt) <= rows.size();) {
          for (int r = 0; r < rows_per_stmt; ++r, ++i) {
            (void)insert->BindInt64(4 * r + 1, rows[i].tag_id);
            (void)insert->BindInt64(4 * r + 2, rows[i].ts_us);
            (void)insert->BindDouble(4 * r + 3, rows[i].value);
            (void)insert->BindInt64(4 * r + 4, 0);
          }
          (void)insert->Run();
          insert->Reset();
        }
        (void)db->Exec("COMMIT", "commit");
        sent += static_cast<int64_t>(i);  // A tail shorter than one statement is not sent.
      }
    }
    insert = internal::SqliteStmt();
  }
  state.SetItemsProcessed(sent);
  if (CountRows(path, "samples") != sent) {
    state.SkipWithError("answer check failed: rows in the file != samples inserted");
  }
}

BENCHMARK(BM_WriterIngest)
    ->ArgNames({"batch", "producers", "full_sync"})
    ->Args({100, 16, 1})  // Many small concurrent calls: what group commit is for.
    ->Args({1'000, 8, 1})
    ->Args({1'000, 1, 1})
    ->Args({10'000, 1, 1})
    ->Args({100'000, 1, 1})
    ->Args({10'000, 2, 1})
    ->Args({100'000, 2, 1})
    ->Args({10'000, 1, 0})
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime();
BENCHMARK(BM_RawInsert)
    ->ArgNames({"batch", "without_rowid", "rows_per_stmt"})
    ->Args({1'000, 1, 1})
    ->Args({10'000, 1, 1})
    ->Args({100'000, 1, 1})
    ->Args({10'000, 0, 1})
    ->Args({10'000, 1, 64})
    ->Args({10'000, 0, 64})
    ->Args({100'000, 1, 64})
    ->Args({100'000, 0, 64})
    ->Unit(benchmark::kMillisecond)
    ->MeasureProcessCPUTime()
    ->UseRealTime();

}  // namespace
}  // namespace fmpc

BENCHMARK_MAIN();
