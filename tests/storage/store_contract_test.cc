// The contract of SampleStore and RuleSetRepository, run against every implementation: the real
// SQLite file, PostgreSQL and the in-memory fake the server's unit tests use. A behaviour that
// differs between them fails here.
#include <cmath>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "storage/sqlite_store.h"
#include "storage/testing/memory_store.h"
#include "testing/store_backends.h"
#include "testing/temp_dir.h"

namespace fmpc {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

class StoreContractTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    if (GetParam() == "memory") {
      auto memory = std::make_unique<MemoryStore>();
      samples_ = memory.get();
      repo_ = memory.get();
      owner_ = std::move(memory);
    } else {
      std::optional<std::string> where = testing::NewStoreLocation(GetParam(), dir_, "contract.db");
      if (!where) GTEST_SKIP() << testing::kNoPostgres;
      absl::StatusOr<std::unique_ptr<Store>> store = testing::OpenStore(GetParam(), *where);
      ASSERT_TRUE(store.ok()) << store.status();
      samples_ = store->get();
      repo_ = store->get();
      owner_ = *std::move(store);
    }
  }

  IngestResult Ingest(std::vector<HistorianSample> samples, DuplicatePolicy policy) {
    std::vector<SampleBatch> b(1);
    b[0].samples = std::move(samples);
    b[0].duplicate_policy = policy;
    absl::StatusOr<IngestResult> r = samples_->Ingest(std::move(b));
    EXPECT_TRUE(r.ok()) << r.status();
    return r.ok() ? *r : IngestResult{};
  }

  testing::TempDir dir_;
  std::shared_ptr<void> owner_;
  SampleStore* samples_ = nullptr;
  RuleSetRepository* repo_ = nullptr;
};

TEST_P(StoreContractTest, DuplicatePoliciesCountAndStoreAlike) {
  IngestResult first = Ingest({{"y", 2, 2.0, Quality::kGood},
                               {"y", 1, 1.0, Quality::kGood},
                               {"y", 1, 1.5, Quality::kUncertain}},
                              DuplicatePolicy::kReplace);
  EXPECT_EQ(first.accepted, 2);
  EXPECT_EQ(first.replaced, 1);
  IngestResult second = Ingest({{"y", 1, 9.0, Quality::kGood}, {"y", 3, 3.0, Quality::kBad}},
                               DuplicatePolicy::kKeepFirst);
  EXPECT_EQ(second.accepted, 1);
  EXPECT_EQ(second.kept_first_skipped, 1);
  SampleQuery q;
  q.tags = {"y"};
  absl::StatusOr<std::vector<TagSeries>> s = samples_->Query(q);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_THAT((*s)[0].points,
              ElementsAre(StoredPoint{1, 1.5, Quality::kUncertain},
                          StoredPoint{2, 2.0, Quality::kGood}, StoredPoint{3, 3.0, Quality::kBad}));
}

TEST_P(StoreContractTest, LatestWindowAndErrorsAlike) {
  std::vector<HistorianSample> many;
  for (int i = 0; i < 10; ++i) many.push_back({"y", i * 10, double(i), Quality::kGood});
  many.push_back({"y", 95, std::nan(""), Quality::kBad});
  many.push_back({"", 1, 1.0, Quality::kGood});
  IngestResult r = Ingest(many, DuplicatePolicy::kReplace);
  EXPECT_EQ(r.rejected, 1);
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_EQ(r.errors[0].field, "tag");
  SampleQuery q;
  q.tags = {"y"};
  q.order = SampleOrder::kDescending;
  q.limit = 2;
  q.exclude_bad = true;
  q.to_us = 90;
  absl::StatusOr<std::vector<TagSeries>> s = samples_->Query(q);
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_TRUE((*s)[0].truncated);
  EXPECT_THAT((*s)[0].points, ElementsAre(StoredPoint{80, 8.0, Quality::kGood},
                                          StoredPoint{70, 7.0, Quality::kGood}));
  q.tags = {"nope"};
  EXPECT_EQ(samples_->Query(q).status().code(), absl::StatusCode::kNotFound);
  q.tags = {};
  EXPECT_EQ(samples_->Query(q).status().code(), absl::StatusCode::kInvalidArgument);
  absl::StatusOr<std::vector<TagInfo>> tags = samples_->ListTags("");
  ASSERT_TRUE(tags.ok());
  ASSERT_EQ(tags->size(), 1u);
  EXPECT_EQ((*tags)[0].first_timestamp_us, 0);
  EXPECT_EQ((*tags)[0].last_timestamp_us, 95);
}

TEST_P(StoreContractTest, RuleSetLifecycleAlike) {
  ASSERT_TRUE(repo_->CreateModel("m", "spec", {{"y", "K"}}).ok());
  EXPECT_EQ(repo_->CreateModel("m", "spec", {}).status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(repo_->GetRuleSet("m", 0).status().code(), absl::StatusCode::kFailedPrecondition);
  NewRuleSet set;
  set.r_blob = "R";
  set.s_blob = "S";
  set.stats.fractal_rule_count = 3;
  EXPECT_EQ(repo_->AddRuleSet("m", set, true)->version, 1);
  EXPECT_EQ(repo_->AddRuleSet("m", set, false)->version, 2);
  EXPECT_EQ(repo_->AddRuleSet("m", set, true)->version, 3);
  absl::StatusOr<std::vector<RuleSetInfo>> list = repo_->ListRuleSets("m");
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->size(), 3u);
  EXPECT_EQ((*list)[0].version, 3);
  EXPECT_TRUE((*list)[0].active);
  EXPECT_EQ((*list)[1].r_blob_bytes, 1);
  absl::StatusOr<Activation> a = repo_->ActivateRuleSet("m", 2);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(a->previous_version, 3);
  EXPECT_EQ(repo_->GetRuleSet("m", 0)->info.version, 2);
  EXPECT_EQ(repo_->RollbackRuleSet("m")->active_version, 3);
  EXPECT_EQ(repo_->RollbackRuleSet("m")->active_version, 1);
  absl::Status none = repo_->RollbackRuleSet("m").status();
  EXPECT_EQ(none.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(repo_->ActivateRuleSet("m", 7).status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(repo_->GetModel("m")->active_version, 1);
  EXPECT_EQ(*repo_->DeleteModel("m"), 3);
  absl::Status gone = repo_->GetModel("m").status();
  EXPECT_EQ(gone.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(gone.message()), HasSubstr("model: no model named 'm'"));
  absl::StatusOr<std::vector<TagInfo>> tags = samples_->ListTags("y");
  ASSERT_TRUE(tags.ok());
  ASSERT_EQ(tags->size(), 1u);
  EXPECT_EQ((*tags)[0].unit, "K");
}

INSTANTIATE_TEST_SUITE_P(BothStores, StoreContractTest,
                         ::testing::Values("sqlite", "postgresql", "memory"),
                         [](const ::testing::TestParamInfo<std::string>& param) {
                           return param.param;
                         });

TEST(MemoryStore, FailWritesWithMakesWritesFailWithoutChanges) {
  MemoryStore store;
  store.FailWritesWith(absl::UnavailableError("disk gone"));
  std::vector<SampleBatch> b(1);
  b[0].samples = {{"y", 1, 1.0, Quality::kGood}};
  EXPECT_EQ(store.Ingest(b).status().code(), absl::StatusCode::kUnavailable);
  EXPECT_EQ(store.CreateModel("m", "", {}).status().code(), absl::StatusCode::kUnavailable);
  store.FailWritesWith(absl::OkStatus());
  EXPECT_TRUE(store.ListTags("")->empty());
  EXPECT_TRUE(store.Ingest(b).ok());
}

}  // namespace
}  // namespace fmpc
