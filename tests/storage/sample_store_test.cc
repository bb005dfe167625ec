// Historian storage on a real SQLite file: round trips, duplicate policies, out-of-order and BAD
// samples, latest-window reads, validation errors, read-your-writes across threads.
#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <tuple>
#include <utility>
#include <vector>

#include "absl/synchronization/notification.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "storage/sqlite_store.h"
#include "testing/store_backends.h"
#include "testing/temp_dir.h"

namespace fmpc {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

class SampleStoreTestBase : public testing::StoreFixture {
 protected:
  void SetUp() override {
    if (!OpenNewStore("historian.db")) GTEST_SKIP() << testing::kNoPostgres;
    ASSERT_FALSE(HasFatalFailure());
  }

  static HistorianSample S(std::string tag, int64_t ts, double value, Quality q = Quality::kGood) {
    return HistorianSample{std::move(tag), ts, value, q};
  }

  IngestResult MustIngest(std::vector<HistorianSample> samples,
                          DuplicatePolicy policy = DuplicatePolicy::kReplace) {
    std::vector<SampleBatch> batches(1);
    batches[0].samples = std::move(samples);
    batches[0].duplicate_policy = policy;
    absl::StatusOr<IngestResult> result = store_->Ingest(std::move(batches));
    EXPECT_TRUE(result.ok()) << result.status();
    return result.ok() ? *result : IngestResult{};
  }

  // Stores y@10 = 1.0, then ingests y@10 = 5.0 (UNCERTAIN) and y@20 = 2.0 under `policy`; that
  // call's (accepted, replaced, kept_first_skipped).
  std::tuple<int64_t, int64_t, int64_t> IngestOverStoredSample(DuplicatePolicy policy) {
    MustIngest({S("y", 10, 1.0)});
    const IngestResult r =
        MustIngest({S("y", 10, 5.0, Quality::kUncertain), S("y", 20, 2.0)}, policy);
    return {r.accepted, r.replaced, r.kept_first_skipped};
  }

  std::vector<StoredPoint> All(const std::string& tag) {
    SampleQuery q;
    q.tags = {tag};
    absl::StatusOr<std::vector<TagSeries>> series = store_->Query(q);
    EXPECT_TRUE(series.ok()) << series.status();
    if (!series.ok() || series->size() != 1) return {};
    return (*series)[0].points;
  }
};

// Every test below runs on both stores (PgStore/SampleStoreTest.*/sqlite and /postgresql).
class SampleStoreTest : public SampleStoreTestBase,
                        public ::testing::WithParamInterface<std::string> {
 protected:
  std::string Backend() const override { return GetParam(); }
};

// What only the SQLite file has (its options, its tail, its backup).
class SqliteSampleStoreTest : public SampleStoreTestBase {
 protected:
  std::string Backend() const override { return "sqlite"; }
};

TEST_P(SampleStoreTest, IngestedSamplesReadBackExactly) {
  IngestResult r = MustIngest({S("TI-101", 1000, 412.5), S("TI-101", 2000, 413.25),
                               S("FI-7", 1500, -0.125, Quality::kUncertain)});
  EXPECT_EQ(r.batches, 1);
  EXPECT_EQ(r.samples, 3);
  EXPECT_EQ(r.accepted, 3);
  EXPECT_EQ(r.rejected, 0);
  EXPECT_THAT(All("TI-101"), ElementsAre(StoredPoint{1000, 412.5, Quality::kGood},
                                         StoredPoint{2000, 413.25, Quality::kGood}));
  EXPECT_THAT(All("FI-7"), ElementsAre(StoredPoint{1500, -0.125, Quality::kUncertain}));
}

TEST_P(SampleStoreTest, SamplesSurviveReopen) {
  MustIngest({S("y", 10, 1.0), S("y", 20, 2.0)});
  ASSERT_NO_FATAL_FAILURE(Reopen());
  EXPECT_THAT(All("y"), ElementsAre(StoredPoint{10, 1.0, Quality::kGood},
                                    StoredPoint{20, 2.0, Quality::kGood}));
}

TEST_P(SampleStoreTest, ReplacePolicyOverwritesAndCountsReplaced) {
  EXPECT_EQ(IngestOverStoredSample(DuplicatePolicy::kReplace), std::make_tuple(1, 1, 0));
  EXPECT_THAT(All("y"), ElementsAre(StoredPoint{10, 5.0, Quality::kUncertain},
                                    StoredPoint{20, 2.0, Quality::kGood}));
}

TEST_P(SampleStoreTest, KeepFirstPolicyKeepsStoredSample) {
  EXPECT_EQ(IngestOverStoredSample(DuplicatePolicy::kKeepFirst), std::make_tuple(1, 0, 1));
  EXPECT_THAT(All("y"), ElementsAre(StoredPoint{10, 1.0, Quality::kGood},
                                    StoredPoint{20, 2.0, Quality::kGood}));
}

TEST_P(SampleStoreTest, DuplicatesWithinOneBatchApplyInOrder) {
  IngestResult replace = MustIngest({S("a", 1, 1.0), S("a", 1, 2.0), S("a", 1, 3.0)});
  EXPECT_EQ(replace.accepted, 1);
  EXPECT_EQ(replace.replaced, 2);
  EXPECT_THAT(All("a"), ElementsAre(StoredPoint{1, 3.0, Quality::kGood}));
  IngestResult keep = MustIngest({S("b", 1, 1.0), S("b", 1, 2.0)}, DuplicatePolicy::kKeepFirst);
  EXPECT_EQ(keep.accepted, 1);
  EXPECT_EQ(keep.kept_first_skipped, 1);
  EXPECT_THAT(All("b"), ElementsAre(StoredPoint{1, 1.0, Quality::kGood}));
}

TEST_P(SampleStoreTest, OutOfOrderSamplesAreAcceptedAndReadSorted) {
  IngestResult r = MustIngest({S("y", 30, 3.0), S("y", 10, 1.0)});
  EXPECT_EQ(r.accepted, 2);
  MustIngest({S("y", 20, 2.0)});
  EXPECT_THAT(All("y"), ElementsAre(StoredPoint{10, 1.0, Quality::kGood},
                                    StoredPoint{20, 2.0, Quality::kGood},
                                    StoredPoint{30, 3.0, Quality::kGood}));
}

TEST_P(SampleStoreTest, BadSamplesAreStoredIncludingNaNAndCanBeExcluded) {
  IngestResult r = MustIngest(
      {S("y", 10, 1.0), S("y", 20, std::nan(""), Quality::kBad), S("y", 30, 7.0, Quality::kBad)});
  EXPECT_EQ(r.accepted, 3);
  std::vector<StoredPoint> all = All("y");
  ASSERT_EQ(all.size(), 3u);
  EXPECT_EQ(all[1].quality, Quality::kBad);
  EXPECT_TRUE(std::isnan(all[1].value));
  EXPECT_EQ(all[2], (StoredPoint{30, 7.0, Quality::kBad}));
  SampleQuery q;
  q.tags = {"y"};
  q.exclude_bad = true;
  absl::StatusOr<std::vector<TagSeries>> good = store_->Query(q);
  ASSERT_TRUE(good.ok()) << good.status();
  EXPECT_THAT((*good)[0].points, ElementsAre(StoredPoint{10, 1.0, Quality::kGood}));
}

// Large random batches (which take the multi-row insert path) with many duplicate keys, inside
// and across batches, under both policies: counts and contents must equal applying every
// sample one by one in order, as a std::map does.
TEST_P(SampleStoreTest, LargeBatchesMatchOneByOneReference) {
  std::mt19937 rng(42);
  std::uniform_int_distribution<int> tag(0, 2), ts(0, 400), policy(0, 1);
  std::map<std::pair<std::string, int64_t>, double> reference;
  for (int call = 0; call < 6; ++call) {
    IngestResult expected;
    std::vector<SampleBatch> batches(3);
    for (SampleBatch& b : batches) {
      b.duplicate_policy =
          policy(rng) == 0 ? DuplicatePolicy::kReplace : DuplicatePolicy::kKeepFirst;
      for (int i = 0; i < 300; ++i) {
        HistorianSample s = S("r" + std::to_string(tag(rng)), ts(rng), call * 1000.0 + i);
        const auto key = std::make_pair(s.tag, s.timestamp_us);
        auto it = reference.find(key);
        if (it == reference.end()) {
          reference.emplace(key, s.value);
          ++expected.accepted;
        } else if (b.duplicate_policy == DuplicatePolicy::kReplace) {
          it->second = s.value;
          ++expected.replaced;
        } else {
          ++expected.kept_first_skipped;
        }
        b.samples.push_back(std::move(s));
      }
    }
    absl::StatusOr<IngestResult> r = store_->Ingest(std::move(batches));
    ASSERT_TRUE(r.ok()) << r.status();
    EXPECT_EQ(r->samples, 900);
    EXPECT_EQ(r->accepted, expected.accepted) << "call " << call;
    EXPECT_EQ(r->replaced, expected.replaced) << "call " << call;
    EXPECT_EQ(r->kept_first_skipped, expected.kept_first_skipped) << "call " << call;
  }
  SampleQuery q;
  q.tags = {"r0", "r1", "r2"};
  absl::StatusOr<std::vector<TagSeries>> series = store_->Query(q);
  ASSERT_TRUE(series.ok()) << series.status();
  std::map<std::pair<std::string, int64_t>, double> stored;
  for (const TagSeries& t : *series) {
    for (const StoredPoint& p : t.points)
      stored.emplace(std::make_pair(t.tag, p.timestamp_us), p.value);
  }
  EXPECT_EQ(stored, reference);
}

TEST_P(SampleStoreTest, InvalidSamplesAreRejectedByIndexAndTheRestStored) {
  std::vector<SampleBatch> batches(2);
  batches[0].samples = {S("ok", 1, 1.0), S("", 2, 1.0), S("ok", -5, 1.0)};
  batches[1].samples = {S("ok", 3, std::numeric_limits<double>::infinity()), S("bad\ttag", 4, 1.0),
                        S("ok", 5, 5.0)};
  absl::StatusOr<IngestResult> r = store_->Ingest(std::move(batches));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->samples, 6);
  EXPECT_EQ(r->accepted, 2);
  EXPECT_EQ(r->rejected, 4);
  ASSERT_EQ(r->errors.size(), 4u);
  EXPECT_EQ(r->errors[0].batch_index, 0);
  EXPECT_EQ(r->errors[0].sample_index, 1);
  EXPECT_EQ(r->errors[0].field, "tag");
  EXPECT_EQ(r->errors[1].sample_index, 2);
  EXPECT_EQ(r->errors[1].field, "timestamp_us");
  EXPECT_EQ(r->errors[2].batch_index, 1);
  EXPECT_EQ(r->errors[2].sample_index, 0);
  EXPECT_EQ(r->errors[2].field, "value");
  EXPECT_THAT(r->errors[2].message, HasSubstr("must be finite unless quality is BAD"));
  EXPECT_EQ(r->errors[3].field, "tag");
  EXPECT_THAT(All("ok"), ElementsAre(StoredPoint{1, 1.0, Quality::kGood},
                                     StoredPoint{5, 5.0, Quality::kGood}));
}

TEST_P(SampleStoreTest, OversizedBatchIsRejectedWhole) {
  std::vector<SampleBatch> batches(1);
  batches[0].samples.assign(kMaxBatchSamples + 1, S("y", 1, 1.0));
  absl::StatusOr<IngestResult> r = store_->Ingest(std::move(batches));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->rejected, static_cast<int64_t>(kMaxBatchSamples + 1));
  ASSERT_EQ(r->errors.size(), 1u);
  EXPECT_EQ(r->errors[0].sample_index, -1);
  EXPECT_EQ(r->errors[0].field, "samples");
}

TEST_P(SampleStoreTest, ErrorListIsCappedButCountsAreNot) {
  std::vector<HistorianSample> bad(250, S("", 1, 1.0));
  IngestResult r = MustIngest(bad);
  EXPECT_EQ(r.rejected, 250);
  EXPECT_EQ(r.errors.size(), kMaxReportedIngestErrors);
}

TEST_P(SampleStoreTest, LatestWindowReadsNewestFirstWithTruncation) {
  std::vector<HistorianSample> samples;
  for (int i = 0; i < 50; ++i) samples.push_back(S("y", 100 * i, i));
  samples.push_back(S("y", 5000, -1.0, Quality::kBad));
  MustIngest(samples);
  SampleQuery q;
  q.tags = {"y"};
  q.order = SampleOrder::kDescending;
  q.limit = 3;
  q.exclude_bad = true;
  absl::StatusOr<std::vector<TagSeries>> latest = store_->Query(q);
  ASSERT_TRUE(latest.ok()) << latest.status();
  EXPECT_TRUE((*latest)[0].truncated);
  EXPECT_THAT((*latest)[0].points, ElementsAre(StoredPoint{4900, 49, Quality::kGood},
                                               StoredPoint{4800, 48, Quality::kGood},
                                               StoredPoint{4700, 47, Quality::kGood}));
  // The latest window before a time: to_us is exclusive.
  q.to_us = 4700;
  latest = store_->Query(q);
  ASSERT_TRUE(latest.ok()) << latest.status();
  EXPECT_EQ((*latest)[0].points.front().timestamp_us, 4600);
}

TEST_P(SampleStoreTest, RangeQueryIsHalfOpenAndPerTagInRequestOrder) {
  MustIngest({S("a", 10, 1), S("a", 20, 2), S("a", 30, 3), S("b", 20, 9)});
  SampleQuery q;
  q.tags = {"b", "a"};
  q.from_us = 20;
  q.to_us = 30;
  absl::StatusOr<std::vector<TagSeries>> series = store_->Query(q);
  ASSERT_TRUE(series.ok()) << series.status();
  ASSERT_EQ(series->size(), 2u);
  EXPECT_EQ((*series)[0].tag, "b");
  EXPECT_THAT((*series)[0].points, ElementsAre(StoredPoint{20, 9, Quality::kGood}));
  EXPECT_THAT((*series)[1].points, ElementsAre(StoredPoint{20, 2, Quality::kGood}));
  EXPECT_FALSE((*series)[1].truncated);
}

TEST_P(SampleStoreTest, BadQueriesNameTheField) {
  MustIngest({S("a", 10, 1)});
  SampleQuery q;
  EXPECT_THAT(std::string(store_->Query(q).status().message()), HasSubstr("tags"));
  q.tags = {"a", "a"};
  EXPECT_THAT(std::string(store_->Query(q).status().message()), HasSubstr("tags[1]"));
  q.tags = {"a"};
  q.from_us = 10;
  q.to_us = 5;
  EXPECT_EQ(store_->Query(q).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(store_->Query(q).status().message()), HasSubstr("to_us"));
  q.to_us = 0;
  q.limit = -1;
  EXPECT_THAT(std::string(store_->Query(q).status().message()), HasSubstr("limit"));
  q.limit = 0;
  q.tags = {"a", "nope"};
  absl::Status missing = store_->Query(q).status();
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(missing.message()), HasSubstr("tags[1]: unknown tag 'nope'"));
}

TEST_P(SampleStoreTest, ListTagsReportsRangeAndUnitsSortedByPrefix) {
  MustIngest({S("T2", 50, 1), S("T1", 10, 1), S("T1", 90, 1), S("F1", 5, 1)});
  ASSERT_TRUE(store_->SetTagUnit("T1", "K").ok());
  ASSERT_TRUE(store_->SetTagUnit("T9", "K").ok());  // A tag without samples.
  absl::StatusOr<std::vector<TagInfo>> tags = store_->ListTags("T");
  ASSERT_TRUE(tags.ok()) << tags.status();
  ASSERT_EQ(tags->size(), 3u);
  EXPECT_EQ((*tags)[0].name, "T1");
  EXPECT_EQ((*tags)[0].unit, "K");
  EXPECT_EQ((*tags)[0].first_timestamp_us, 10);
  EXPECT_EQ((*tags)[0].last_timestamp_us, 90);
  EXPECT_GT((*tags)[0].created_us, 0);
  EXPECT_EQ((*tags)[1].name, "T2");
  EXPECT_EQ((*tags)[1].unit, "");
  EXPECT_EQ((*tags)[2].name, "T9");
  EXPECT_EQ((*tags)[2].last_timestamp_us, 0);
  absl::StatusOr<std::vector<TagInfo>> all = store_->ListTags("");
  ASSERT_TRUE(all.ok());
  EXPECT_EQ(all->size(), 4u);
  EXPECT_EQ(store_->SetTagUnit("", "K").code(), absl::StatusCode::kInvalidArgument);
}

TEST_P(SampleStoreTest, AsyncIngestAcknowledgesAfterCommitAndIsVisible) {
  absl::Notification done;
  absl::StatusOr<IngestResult> got;
  std::vector<SampleBatch> batches(1);
  batches[0].samples = {S("y", 1, 1.0), S("", 2, 2.0)};
  store_->IngestAsync(std::move(batches), [&](absl::StatusOr<IngestResult> r) {
    got = std::move(r);
    done.Notify();
  });
  done.WaitForNotification();
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->accepted, 1);
  EXPECT_EQ(got->rejected, 1);
  EXPECT_THAT(All("y"), ElementsAre(StoredPoint{1, 1.0, Quality::kGood}));
}

TEST_P(SampleStoreTest, ConcurrentWritersAreAllCommittedAndReadYourWrites) {
  constexpr int kThreads = 4;
  constexpr int kCalls = 50;
  std::vector<std::thread> threads;
  std::vector<int> failures(kThreads, 0);
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([this, t, &failures] {
      const std::string tag = "w" + std::to_string(t);
      for (int c = 0; c < kCalls; ++c) {
        std::vector<SampleBatch> b(1);
        for (int i = 0; i < 10; ++i) b[0].samples.push_back(S(tag, c * 10 + i, c));
        absl::StatusOr<IngestResult> r = store_->Ingest(std::move(b));
        // Read-your-writes: the acknowledged call is visible to the next read on this thread.
        SampleQuery q;
        q.tags = {tag};
        q.order = SampleOrder::kDescending;
        q.limit = 1;
        absl::StatusOr<std::vector<TagSeries>> latest = store_->Query(q);
        if (!r.ok() || r->accepted != 10 || !latest.ok() ||
            (*latest)[0].points.at(0).timestamp_us != c * 10 + 9) {
          ++failures[static_cast<size_t>(t)];
        }
      }
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) EXPECT_EQ(failures[static_cast<size_t>(t)], 0) << t;
  for (int t = 0; t < kThreads; ++t) {
    EXPECT_EQ(All("w" + std::to_string(t)).size(), static_cast<size_t>(kCalls * 10));
  }
  if (GetParam() != "sqlite") return;  // The writer's counters are the file's.
  const StoreStats stats = static_cast<SqliteStore&>(*store_).stats();
  EXPECT_EQ(stats.operations, kThreads * kCalls);
  EXPECT_LE(stats.transactions, stats.operations);
  EXPECT_EQ(stats.failed_commits, 0);
  EXPECT_EQ(stats.tail_tags, kThreads);  // After each tag's first read, memory answered.
  EXPECT_GT(stats.tail_answers, kThreads * (kCalls - 2));
}

// Points equal as the file stores them: NaN (BAD only) equals NaN.
bool SamePoints(const std::vector<TagSeries>& a, const std::vector<TagSeries>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (a[i].tag != b[i].tag || a[i].truncated != b[i].truncated ||
        a[i].points.size() != b[i].points.size()) {
      return false;
    }
    for (size_t k = 0; k < a[i].points.size(); ++k) {
      const StoredPoint& p = a[i].points[k];
      const StoredPoint& q = b[i].points[k];
      const bool same_value = p.value == q.value || (std::isnan(p.value) && std::isnan(q.value));
      if (p.timestamp_us != q.timestamp_us || p.quality != q.quality || !same_value) return false;
    }
  }
  return true;
}

// The in-memory tail against the file alone: the same writes (new, out of order, duplicates
// under both policies, BAD with NaN) and the same reads (latest, recent windows, old ranges)
// give the same answers, with a tail small enough that it trims and must hand reads back.
TEST_F(SqliteSampleStoreTest, TailAnswersLikeTheFile) {
  SqliteStoreOptions small = FileOptions();
  small.path = dir_.File("tail.db");
  small.tail_points_per_tag = 16;
  SqliteStoreOptions none = FileOptions();
  none.path = dir_.File("file_only.db");
  none.tail_points_per_tag = 0;
  absl::StatusOr<std::unique_ptr<SqliteStore>> tailed = SqliteStore::Open(small);
  absl::StatusOr<std::unique_ptr<SqliteStore>> file_only = SqliteStore::Open(none);
  ASSERT_TRUE(tailed.ok() && file_only.ok());
  std::mt19937 rng(7);
  const std::vector<std::string> tags = {"a", "b", "c"};
  int64_t newest = 0;
  int mismatches = 0;
  for (int step = 0; step < 400; ++step) {
    std::vector<SampleBatch> batches(1);
    batches[0].duplicate_policy =
        rng() % 3 == 0 ? DuplicatePolicy::kKeepFirst : DuplicatePolicy::kReplace;
    const int count = 1 + static_cast<int>(rng() % 6);
    for (int i = 0; i < count; ++i) {
      // Mostly new samples; some rewrite or fill in the recent past, some go far back.
      const int kind = static_cast<int>(rng() % 10);
      int64_t ts = kind < 6   ? ++newest
                   : kind < 9 ? newest - static_cast<int64_t>(rng() % 20)
                              : static_cast<int64_t>(rng() % 50);
      ts = std::max<int64_t>(ts, 0);
      const bool bad = rng() % 8 == 0;
      batches[0].samples.push_back(S(tags[rng() % tags.size()], ts,
                                     bad && rng() % 2 == 0 ? std::nan("") : ts * 0.5 + step,
                                     bad ? Quality::kBad : Quality::kGood));
    }
    ASSERT_TRUE((*tailed)->Ingest(batches).ok());
    ASSERT_TRUE((*file_only)->Ingest(batches).ok());
    SampleQuery q;
    q.tags = {tags[rng() % tags.size()]};
    if (rng() % 2 == 0) q.tags.push_back(tags[rng() % tags.size()] == q.tags[0] ? "c" : "a");
    if (q.tags.size() == 2 && q.tags[0] == q.tags[1]) q.tags.pop_back();
    q.exclude_bad = rng() % 2 == 0;
    switch (rng() % 4) {
      case 0:  // The latest sample.
        q.order = SampleOrder::kDescending;
        q.limit = 1;
        break;
      case 1:  // A recent window.
        q.from_us = std::max<int64_t>(0, newest - static_cast<int64_t>(rng() % 30));
        q.to_us = rng() % 2 == 0 ? 0 : newest + 1;
        q.limit = rng() % 2 == 0 ? 0 : 1 + static_cast<int64_t>(rng() % 8);
        break;
      case 2:  // The latest few before a time.
        q.order = SampleOrder::kDescending;
        q.to_us = std::max<int64_t>(1, newest - static_cast<int64_t>(rng() % 10));
        q.limit = 1 + static_cast<int64_t>(rng() % 20);
        break;
      default:  // Old history.
        q.from_us = static_cast<int64_t>(rng() % 40);
        q.to_us = q.from_us + 1 + static_cast<int64_t>(rng() % 60);
        break;
    }
    absl::StatusOr<std::vector<TagSeries>> got = (*tailed)->Query(q);
    absl::StatusOr<std::vector<TagSeries>> want = (*file_only)->Query(q);
    ASSERT_EQ(got.ok(), want.ok()) << step;
    if (got.ok() && !SamePoints(*got, *want)) ++mismatches;
  }
  EXPECT_EQ(mismatches, 0);
  // The comparison meant something: memory answered many reads.
  const StoreStats stats = (*tailed)->stats();
  EXPECT_EQ(stats.tail_tags, 3);
  EXPECT_GT(stats.tail_answers, 100);
  EXPECT_EQ((*file_only)->stats().tail_answers, 0);
}

// A tag whose tail is loaded while another thread keeps writing it misses nothing, and every
// read sees every sample acknowledged before it began.
TEST_F(SqliteSampleStoreTest, TailLoadedDuringWritesMissesNothing) {
  constexpr int kSamples = 1500;
  std::atomic<int64_t> acknowledged{-1};
  std::atomic<int> stale_reads{0};
  std::atomic<bool> writing{true};
  std::thread writer([&] {
    for (int i = 0; i < kSamples; ++i) {
      std::vector<SampleBatch> b(1);
      b[0].samples = {S("r", i, i)};
      if (store_->Ingest(std::move(b)).ok()) acknowledged.store(i);
    }
    writing.store(false);
  });
  std::thread reader([&] {
    SampleQuery q;
    q.tags = {"r"};
    q.order = SampleOrder::kDescending;
    q.limit = 1;
    while (writing.load()) {
      const int64_t before = acknowledged.load();
      absl::StatusOr<std::vector<TagSeries>> latest = store_->Query(q);
      if (before < 0) continue;  // The tag may not exist yet.
      if (!latest.ok() || (*latest)[0].points.empty() ||
          (*latest)[0].points[0].timestamp_us < before) {
        stale_reads.fetch_add(1);
      }
    }
  });
  writer.join();
  reader.join();
  EXPECT_EQ(stale_reads.load(), 0);
  EXPECT_EQ(acknowledged.load(), kSamples - 1);
  SampleQuery recent;
  recent.tags = {"r"};
  recent.from_us = kSamples - 300;
  const int64_t answers_before = sqlite().stats().tail_answers;
  absl::StatusOr<std::vector<TagSeries>> window = store_->Query(recent);
  ASSERT_TRUE(window.ok()) << window.status();
  EXPECT_EQ(sqlite().stats().tail_answers, answers_before + 1);  // From memory ...
  ASSERT_EQ((*window)[0].points.size(), 300u);                   // ... and complete.
  for (int k = 0; k < 300; ++k) {
    EXPECT_EQ((*window)[0].points[static_cast<size_t>(k)].timestamp_us, kSamples - 300 + k);
  }
}

TEST_F(SqliteSampleStoreTest, FullQueueRefusesAsyncIngestWithResourceExhausted) {
  store_.reset();
  SqliteStoreOptions options = FileOptions();
  options.max_queued_samples = 1;
  absl::StatusOr<std::unique_ptr<SqliteStore>> small = SqliteStore::Open(options);
  ASSERT_TRUE(small.ok()) << small.status();
  store_ = *std::move(small);
  // Flood the queue faster than one writer can commit: some submissions must be refused, and
  // every one that is accepted must be acknowledged OK.
  constexpr int kCalls = 200;
  std::atomic<int> ok{0}, exhausted{0}, other{0}, finished{0};
  for (int c = 0; c < kCalls; ++c) {
    std::vector<SampleBatch> b(1);
    b[0].samples = {S("q", c, 1.0), S("q", c + 100000, 1.0)};
    store_->IngestAsync(std::move(b), [&](absl::StatusOr<IngestResult> r) {
      if (r.ok()) {
        ++ok;
      } else if (absl::IsResourceExhausted(r.status())) {
        ++exhausted;
      } else {
        ++other;
      }
      ++finished;
    });
  }
  while (finished.load() < kCalls) std::this_thread::yield();
  EXPECT_GT(ok.load(), 0);
  EXPECT_GT(exhausted.load(), 0);
  EXPECT_EQ(other.load(), 0);
  EXPECT_EQ(All("q").size(), static_cast<size_t>(2 * ok.load()));
}

TEST_F(SqliteSampleStoreTest, FullDatabaseFailsTheWriteAndKeepsEarlierData) {
  store_.reset();
  SqliteStoreOptions options = FileOptions();
  options.max_database_bytes = 256 * 1024;
  absl::StatusOr<std::unique_ptr<SqliteStore>> small = SqliteStore::Open(options);
  ASSERT_TRUE(small.ok()) << small.status();
  store_ = *std::move(small);
  MustIngest({S("kept", 1, 1.0)});
  absl::Status full;
  int64_t ts = 0;
  for (int call = 0; call < 100 && full.ok(); ++call) {
    std::vector<SampleBatch> b(1);
    for (int i = 0; i < 2000; ++i) b[0].samples.push_back(S("fill", ts++, 1.0));
    full = store_->Ingest(std::move(b)).status();
  }
  EXPECT_EQ(full.code(), absl::StatusCode::kResourceExhausted) << full;
  EXPECT_THAT(std::string(full.message()), HasSubstr("full"));
  // The failed call left nothing behind, the store still answers, and earlier data is intact.
  EXPECT_THAT(All("kept"), ElementsAre(StoredPoint{1, 1.0, Quality::kGood}));
  EXPECT_EQ(All("fill").size() % 2000, 0u);
  absl::StatusOr<std::string> integrity = sqlite().IntegrityCheck();
  ASSERT_TRUE(integrity.ok());
  EXPECT_EQ(*integrity, "ok");
}

INSTANTIATE_TEST_SUITE_P(PgStore, SampleStoreTest, ::testing::ValuesIn(testing::kStoreBackends),
                         testing::BackendName);

}  // namespace
}  // namespace fmpc
