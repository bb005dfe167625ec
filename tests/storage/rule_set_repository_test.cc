// Models and versioned rule sets on a real SQLite file: round trips, activation, rollback.
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "storage/sqlite_store.h"
#include "testing/store_backends.h"
#include "testing/temp_dir.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

class RuleSetRepositoryTestBase : public testing::StoreFixture {
 protected:
  void SetUp() override {
    if (!OpenNewStore("models.db")) GTEST_SKIP() << testing::kNoPostgres;
    ASSERT_FALSE(HasFatalFailure());
  }

  static NewRuleSet MakeSet(int seed, size_t blob_bytes = 64) {
    NewRuleSet set;
    set.mode = 2;
    set.from_us = 1000 * seed;
    set.to_us = 2000 * seed;
    set.stats.raw_rule_count = 100 + seed;
    set.stats.incremental_rule_count = 99 + seed;
    set.stats.fractal_rule_count = 7 + seed;
    set.stats.quiescent_rule_count = 1;
    set.stats.fractal_dimension = 1.25 + seed;
    set.stats.r_memory_bytes = 4000;
    set.stats.s_memory_bytes = 300;
    set.stats.build_seconds = 0.5;
    set.stats.samples_used = 2000;
    set.stats.segments = 3;
    set.r_blob.resize(blob_bytes);
    set.s_blob.resize(blob_bytes / 2);
    for (size_t i = 0; i < set.r_blob.size(); ++i) {
      set.r_blob[i] = static_cast<char>((i * 31 + static_cast<size_t>(seed)) & 0xff);
    }
    for (size_t i = 0; i < set.s_blob.size(); ++i) {
      set.s_blob[i] = static_cast<char>((i * 17 + static_cast<size_t>(seed)) & 0xff);
    }
    set.r_blob[0] = '\0';  // Embedded NULs must survive.
    return set;
  }

  void MustCreate(const std::string& name) {
    absl::StatusOr<ModelRecord> m = store_->CreateModel(name, "spec-" + name, {});
    ASSERT_TRUE(m.ok()) << m.status();
  }

  int64_t MustAdd(const std::string& model, int seed, bool activate) {
    absl::StatusOr<RuleSetInfo> info = store_->AddRuleSet(model, MakeSet(seed), activate);
    EXPECT_TRUE(info.ok()) << info.status();
    return info.ok() ? info->version : -1;
  }

  int64_t Active(const std::string& model) {
    absl::StatusOr<ModelRecord> m = store_->GetModel(model);
    EXPECT_TRUE(m.ok()) << m.status();
    return m.ok() ? m->active_version : -1;
  }
};

// Every test below runs on both stores (PgStore/RuleSetRepositoryTest.*/sqlite and /postgresql).
class RuleSetRepositoryTest : public RuleSetRepositoryTestBase,
                              public ::testing::WithParamInterface<std::string> {
 protected:
  std::string Backend() const override { return GetParam(); }
};

// What only the SQLite file has (its options, its tail, its backup).
class SqliteRuleSetRepositoryTest : public RuleSetRepositoryTestBase {
 protected:
  std::string Backend() const override { return "sqlite"; }
};

TEST_P(RuleSetRepositoryTest, ModelRoundTripsWithBinarySpec) {
  const std::string spec("\x00\x01\xff binary", 10);
  absl::StatusOr<ModelRecord> created =
      store_->CreateModel("cstr.siso", spec, {{"T", "K"}, {"Ti", ""}});
  ASSERT_TRUE(created.ok()) << created.status();
  absl::StatusOr<ModelRecord> got = store_->GetModel("cstr.siso");
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->name, "cstr.siso");
  EXPECT_EQ(got->spec, spec);
  EXPECT_EQ(got->created_us, created->created_us);
  EXPECT_EQ(got->active_version, 0);
  absl::StatusOr<std::vector<TagInfo>> tags = store_->ListTags("");
  ASSERT_TRUE(tags.ok());
  ASSERT_EQ(tags->size(), 2u);
  EXPECT_EQ((*tags)[0].name, "T");
  EXPECT_EQ((*tags)[0].unit, "K");
}

TEST_P(RuleSetRepositoryTest, DuplicateOrMalformedModelNamesAreRefused) {
  MustCreate("m");
  absl::Status dup = store_->CreateModel("m", "x", {}).status();
  EXPECT_EQ(dup.code(), absl::StatusCode::kAlreadyExists);
  EXPECT_THAT(std::string(dup.message()), HasSubstr("name: model 'm' already exists"));
  absl::Status bad = store_->CreateModel("has space", "x", {}).status();
  EXPECT_EQ(bad.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(bad.message()), HasSubstr("name:"));
  EXPECT_EQ(store_->CreateModel("", "x", {}).status().code(), absl::StatusCode::kInvalidArgument);
  absl::Status bad_tag = store_->CreateModel("n", "x", {{"", "K"}}).status();
  EXPECT_THAT(std::string(bad_tag.message()), HasSubstr("tags[0].tag"));
  EXPECT_EQ(store_->GetModel("n").status().code(), absl::StatusCode::kNotFound);
}

TEST_P(RuleSetRepositoryTest, ListModelsIsSortedByName) {
  MustCreate("b");
  MustCreate("a");
  absl::StatusOr<std::vector<ModelRecord>> models = store_->ListModels();
  ASSERT_TRUE(models.ok());
  ASSERT_EQ(models->size(), 2u);
  EXPECT_EQ((*models)[0].name, "a");
  EXPECT_EQ((*models)[1].name, "b");
}

TEST_P(RuleSetRepositoryTest, RuleSetRoundTripsStatsAndBlobs) {
  MustCreate("m");
  const NewRuleSet set = MakeSet(3, 100'000);
  absl::StatusOr<RuleSetInfo> added = store_->AddRuleSet("m", set, /*activate=*/true);
  ASSERT_TRUE(added.ok()) << added.status();
  EXPECT_EQ(added->version, 1);
  absl::StatusOr<RuleSet> got = store_->GetRuleSet("m", 1);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->r_blob, set.r_blob);
  EXPECT_EQ(got->s_blob, set.s_blob);
  EXPECT_EQ(got->info.stats, set.stats);
  EXPECT_EQ(got->info.mode, 2);
  EXPECT_EQ(got->info.from_us, set.from_us);
  EXPECT_EQ(got->info.to_us, set.to_us);
  EXPECT_EQ(got->info.r_blob_bytes, 100'000);
  EXPECT_EQ(got->info.s_blob_bytes, 50'000);
  EXPECT_TRUE(got->info.active);
  EXPECT_EQ(got->info.created_us, added->created_us);
}

TEST_P(RuleSetRepositoryTest, NaNFractalDimensionAndEmptyBlobsRoundTrip) {
  MustCreate("m");
  NewRuleSet set;
  set.stats.fractal_dimension = std::nan("");
  ASSERT_TRUE(store_->AddRuleSet("m", set, false).ok());
  absl::StatusOr<RuleSet> got = store_->GetRuleSet("m", 1);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_TRUE(std::isnan(got->info.stats.fractal_dimension));
  EXPECT_TRUE(got->r_blob.empty());
  EXPECT_FALSE(got->info.active);
}

TEST_P(RuleSetRepositoryTest, VersionsIncreaseAndListNewestFirst) {
  MustCreate("m");
  MustCreate("other");
  EXPECT_EQ(MustAdd("m", 1, false), 1);
  EXPECT_EQ(MustAdd("other", 1, false), 1);  // Versions are per model.
  EXPECT_EQ(MustAdd("m", 2, true), 2);
  EXPECT_EQ(MustAdd("m", 3, false), 3);
  absl::StatusOr<std::vector<RuleSetInfo>> list = store_->ListRuleSets("m");
  ASSERT_TRUE(list.ok()) << list.status();
  ASSERT_EQ(list->size(), 3u);
  EXPECT_EQ((*list)[0].version, 3);
  EXPECT_EQ((*list)[2].version, 1);
  EXPECT_FALSE((*list)[0].active);
  EXPECT_TRUE((*list)[1].active);
  EXPECT_EQ((*list)[1].stats.raw_rule_count, 102);
  EXPECT_EQ(Active("m"), 2);
  EXPECT_EQ(store_->ListRuleSets("nope").status().code(), absl::StatusCode::kNotFound);
}

TEST_P(RuleSetRepositoryTest, GetActiveWithoutActiveSetIsFailedPrecondition) {
  MustCreate("m");
  MustAdd("m", 1, false);
  absl::Status s = store_->GetRuleSet("m", 0).status();
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(s.message()), HasSubstr("no active rule set"));
  EXPECT_EQ(store_->GetRuleSet("m", 9).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->GetRuleSet("m", -1).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->AddRuleSet("nope", MakeSet(1), true).status().code(),
            absl::StatusCode::kNotFound);
}

TEST_P(RuleSetRepositoryTest, ActivateSwitchesThePointerAndReportsPrevious) {
  MustCreate("m");
  MustAdd("m", 1, true);
  MustAdd("m", 2, false);
  absl::StatusOr<Activation> a = store_->ActivateRuleSet("m", 2);
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->active_version, 2);
  EXPECT_EQ(a->previous_version, 1);
  EXPECT_EQ(Active("m"), 2);
  absl::StatusOr<RuleSet> active = store_->GetRuleSet("m", 0);
  ASSERT_TRUE(active.ok());
  EXPECT_EQ(active->info.version, 2);
  EXPECT_EQ(active->r_blob, MakeSet(2).r_blob);
  // Re-activating the active version is a no-op, not a new history entry.
  a = store_->ActivateRuleSet("m", 2);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->previous_version, 2);
  absl::StatusOr<Activation> back = store_->RollbackRuleSet("m");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->active_version, 1);
}

TEST_P(RuleSetRepositoryTest, ActivateRefusesMissingVersionOrModel) {
  MustCreate("m");
  MustAdd("m", 1, true);
  absl::Status missing = store_->ActivateRuleSet("m", 5).status();
  EXPECT_EQ(missing.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(missing.message()),
              HasSubstr("version: model 'm' has no rule-set version 5"));
  EXPECT_EQ(store_->ActivateRuleSet("m", 0).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->ActivateRuleSet("x", 1).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(Active("m"), 1);
}

TEST_P(RuleSetRepositoryTest, RollbackWalksBackThroughTheActivationHistory) {
  MustCreate("m");
  MustAdd("m", 1, true);
  MustAdd("m", 2, true);
  MustAdd("m", 3, true);
  ASSERT_TRUE(store_->ActivateRuleSet("m", 1).ok());  // History: 1 2 3 1.
  absl::StatusOr<Activation> r = store_->RollbackRuleSet("m");
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_EQ(r->active_version, 3);
  EXPECT_EQ(r->previous_version, 1);
  EXPECT_EQ(store_->RollbackRuleSet("m")->active_version, 2);
  EXPECT_EQ(store_->RollbackRuleSet("m")->active_version, 1);
  absl::Status none = store_->RollbackRuleSet("m").status();
  EXPECT_EQ(none.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(none.message()), HasSubstr("no earlier activation"));
  EXPECT_EQ(Active("m"), 1);
  // The pointer survives a reopen.
  ASSERT_NO_FATAL_FAILURE(Reopen());
  EXPECT_EQ(Active("m"), 1);
}

TEST_P(RuleSetRepositoryTest, RollbackWithoutHistoryIsFailedPrecondition) {
  MustCreate("m");
  EXPECT_EQ(store_->RollbackRuleSet("m").status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(store_->RollbackRuleSet("x").status().code(), absl::StatusCode::kNotFound);
}

TEST_P(RuleSetRepositoryTest, DeleteModelRemovesItsRuleSetsAndNameCanBeReused) {
  MustCreate("m");
  MustAdd("m", 1, true);
  MustAdd("m", 2, true);
  MustCreate("keep");
  MustAdd("keep", 1, true);
  absl::StatusOr<int64_t> deleted = store_->DeleteModel("m");
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  EXPECT_EQ(*deleted, 2);
  EXPECT_EQ(store_->GetModel("m").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store_->DeleteModel("m").status().code(), absl::StatusCode::kNotFound);
  MustCreate("m");
  EXPECT_EQ(MustAdd("m", 5, true), 1);
  EXPECT_EQ(Active("keep"), 1);
  if (GetParam() != "sqlite") return;
  absl::StatusOr<std::string> integrity = static_cast<SqliteStore&>(*store_).IntegrityCheck();
  ASSERT_TRUE(integrity.ok());
  EXPECT_EQ(*integrity, "ok");
}

TEST_F(SqliteRuleSetRepositoryTest, OnlineBackupOpensAsAStoreWithTheSameContent) {
  MustCreate("m");
  MustAdd("m", 1, true);
  std::vector<SampleBatch> b(1);
  b[0].samples = {{"y", 5, 1.5, Quality::kGood}};
  ASSERT_TRUE(store_->Ingest(b).ok());
  const std::string copy = dir_.File("backup.db");
  ASSERT_TRUE(sqlite().BackupTo(copy).ok());
  EXPECT_EQ(sqlite().BackupTo(copy).code(), absl::StatusCode::kAlreadyExists);
  MustAdd("m", 2, true);  // After the snapshot: not in the copy.
  SqliteStoreOptions copy_options;
  copy_options.path = copy;
  absl::StatusOr<std::unique_ptr<SqliteStore>> restored = SqliteStore::Open(copy_options);
  ASSERT_TRUE(restored.ok()) << restored.status();
  EXPECT_EQ((*restored)->GetModel("m")->active_version, 1);
  EXPECT_EQ((*restored)->GetRuleSet("m", 0)->r_blob, MakeSet(1).r_blob);
  SampleQuery q;
  q.tags = {"y"};
  EXPECT_EQ((*restored)->Query(q)->at(0).points.size(), 1u);
  EXPECT_EQ((*restored)->IntegrityCheck().value(), "ok");
}

INSTANTIATE_TEST_SUITE_P(PgStore, RuleSetRepositoryTest,
                         ::testing::ValuesIn(testing::kStoreBackends), testing::BackendName);

}  // namespace
}  // namespace fmpc
