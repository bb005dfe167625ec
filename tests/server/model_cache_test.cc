// ModelCache::Refresh and the ModelRefresher over the in-memory store, changed behind the
// cache's back as another replica would change the shared database.
#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

#include "server/model_refresher.h"
#include "tests/server/memory_context.h"

namespace fmpc::testing {
namespace {

class ModelCacheRefreshTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ctx_.IngestFirstOrderHistory(600);
    ASSERT_TRUE(ctx_.CreateModel(FirstOrderModel("loop")).ok());
    CallbackSink sink;
    absl::StatusOr<fmpc::v1::BuildStatistics> built = ctx_.Rebuild("loop", sink);
    ASSERT_TRUE(built.ok()) << built.status();
    ASSERT_TRUE(cache_.LoadAll(ctx_.store).ok());
    ASSERT_NE(cache_.Get("loop"), nullptr);
    ASSERT_EQ(cache_.Get("loop")->rule_set_version, 1);
  }

  // A second version of "loop" stored and activated by "another replica": the same BLOBs as
  // version 1 under a new number.
  int64_t StoreAnotherVersion() {
    absl::StatusOr<RuleSet> v1 = ctx_.store.GetRuleSet("loop", 1);
    EXPECT_TRUE(v1.ok()) << v1.status();
    NewRuleSet set;
    set.mode = v1->info.mode;
    set.from_us = v1->info.from_us;
    set.to_us = v1->info.to_us;
    set.stats = v1->info.stats;
    set.r_blob = v1->r_blob;
    set.s_blob = v1->s_blob;
    set.arx_blob = v1->arx_blob;
    set.lmn_blob = v1->lmn_blob;
    set.validation = v1->info.validation;
    absl::StatusOr<RuleSetInfo> info = ctx_.store.AddRuleSet("loop", set, /*activate=*/true);
    EXPECT_TRUE(info.ok()) << info.status();
    return info.ok() ? info->version : 0;
  }

  MemoryContext ctx_;
  // The cache of "this replica"; ctx_.cache stands for the replica that built version 1.
  ModelCache cache_{MakeStoredPredictors, 200};
};

TEST_F(ModelCacheRefreshTest, NewActiveVersionIsServedAfterRefresh) {
  const int64_t v2 = StoreAnotherVersion();
  ASSERT_EQ(v2, 2);
  EXPECT_EQ(cache_.Get("loop")->rule_set_version, 1) << "nothing changes before a refresh";
  ASSERT_TRUE(cache_.Refresh(ctx_.store).ok());
  std::shared_ptr<const LoadedModel> loop = cache_.Get("loop");
  ASSERT_NE(loop, nullptr);
  EXPECT_EQ(loop->rule_set_version, 2);
  ASSERT_NE(loop->predictor, nullptr) << loop->load_error;
}

TEST_F(ModelCacheRefreshTest, RollbackAndActivationAreServedAfterRefresh) {
  StoreAnotherVersion();
  ASSERT_TRUE(cache_.Refresh(ctx_.store).ok());
  ASSERT_TRUE(ctx_.store.RollbackRuleSet("loop").ok());
  ASSERT_TRUE(cache_.Refresh(ctx_.store).ok());
  EXPECT_EQ(cache_.Get("loop")->rule_set_version, 1);
  ASSERT_TRUE(ctx_.store.ActivateRuleSet("loop", 2).ok());
  ASSERT_TRUE(cache_.Refresh(ctx_.store).ok());
  EXPECT_EQ(cache_.Get("loop")->rule_set_version, 2);
}

TEST_F(ModelCacheRefreshTest, NewModelIsLoadedAndDeletedOneErased) {
  ASSERT_TRUE(ctx_.CreateModel(FirstOrderModel("second")).ok());
  ASSERT_TRUE(ctx_.store.DeleteModel("loop").ok());
  ASSERT_TRUE(cache_.Refresh(ctx_.store).ok());
  EXPECT_EQ(cache_.Get("loop"), nullptr);
  ASSERT_NE(cache_.Get("second"), nullptr);
  EXPECT_EQ(cache_.Get("second")->rule_set_version, 0);
  EXPECT_EQ(cache_.size(), 1);
}

TEST_F(ModelCacheRefreshTest, ModelDeletedAndCreatedAgainGetsItsNewSpec) {
  ASSERT_TRUE(ctx_.store.DeleteModel("loop").ok());
  // Apart by more than the clock's resolution, so that updated_us tells the two apart.
  std::this_thread::sleep_for(std::chrono::milliseconds(2));
  fmpc::v1::ModelSpec spec = FirstOrderModel("loop");
  spec.set_sample_period_s(2.0);
  ASSERT_TRUE(ctx_.CreateModel(spec).ok());
  ASSERT_TRUE(cache_.Refresh(ctx_.store).ok());
  ASSERT_NE(cache_.Get("loop"), nullptr);
  EXPECT_EQ(cache_.Get("loop")->rule_set_version, 0);
  EXPECT_EQ(cache_.Get("loop")->spec.sample_period_s(), 2.0);
}

TEST_F(ModelCacheRefreshTest, UnchangedModelKeepsItsSnapshot) {
  const std::shared_ptr<const LoadedModel> before = cache_.Get("loop");
  ASSERT_TRUE(cache_.Refresh(ctx_.store).ok());
  ASSERT_TRUE(cache_.Refresh(ctx_.store).ok());
  // The same object: the controllers built on it keep their plans and estimates.
  EXPECT_EQ(cache_.Get("loop").get(), before.get());
}

TEST_F(ModelCacheRefreshTest, VersionPublishedByThisReplicasBuildIsNotReloaded) {
  // SetUp's build published version 1 into the building replica's cache itself.
  const std::shared_ptr<const LoadedModel> built = ctx_.cache.Get("loop");
  ASSERT_NE(built, nullptr);
  ASSERT_TRUE(ctx_.cache.Refresh(ctx_.store).ok());
  EXPECT_EQ(ctx_.cache.Get("loop").get(), built.get());
}

// The repository with a hook that runs right after ListModels has read the list: what this
// replica does while a refresh is under way.
class ListHookRepository final : public RuleSetRepository {
 public:
  ListHookRepository(RuleSetRepository* inner, std::function<void()> after_list)
      : inner_(inner), after_list_(std::move(after_list)) {}
  absl::StatusOr<std::vector<ModelRecord>> ListModels() override {
    absl::StatusOr<std::vector<ModelRecord>> list = inner_->ListModels();
    if (after_list_) std::exchange(after_list_, nullptr)();
    return list;
  }
  absl::StatusOr<ModelRecord> CreateModel(std::string_view name, std::string_view spec,
                                          const std::vector<TagUnit>& tags) override {
    return inner_->CreateModel(name, spec, tags);
  }
  absl::StatusOr<ModelRecord> GetModel(std::string_view name) override {
    return inner_->GetModel(name);
  }
  absl::StatusOr<int64_t> DeleteModel(std::string_view name) override {
    return inner_->DeleteModel(name);
  }
  absl::StatusOr<RuleSetInfo> AddRuleSet(std::string_view model, const NewRuleSet& set,
                                         bool activate) override {
    return inner_->AddRuleSet(model, set, activate);
  }
  absl::StatusOr<std::vector<RuleSetInfo>> ListRuleSets(std::string_view model) override {
    return inner_->ListRuleSets(model);
  }
  absl::StatusOr<RuleSet> GetRuleSet(std::string_view model, int64_t version) override {
    return inner_->GetRuleSet(model, version);
  }
  absl::StatusOr<Activation> ActivateRuleSet(std::string_view model, int64_t version) override {
    return inner_->ActivateRuleSet(model, version);
  }
  absl::StatusOr<Activation> RollbackRuleSet(std::string_view model) override {
    return inner_->RollbackRuleSet(model);
  }

 private:
  RuleSetRepository* inner_;
  std::function<void()> after_list_;
};

TEST_F(ModelCacheRefreshTest, SnapshotsPublishedDuringARefreshAreNotUndone) {
  StoreAnotherVersion();
  std::shared_ptr<const LoadedModel> published;
  ListHookRepository repository(&ctx_.store, [&] {
    // This replica reloads "loop" and creates "fresh" after the list was read.
    ASSERT_TRUE(cache_.Reload(ctx_.store, "loop").ok());
    published = cache_.Get("loop");
    ASSERT_TRUE(ctx_.CreateModel(FirstOrderModel("fresh")).ok());
    ASSERT_TRUE(cache_.Reload(ctx_.store, "fresh").ok());
  });
  ASSERT_TRUE(cache_.Refresh(repository).ok());
  ASSERT_NE(published, nullptr);
  EXPECT_EQ(cache_.Get("loop").get(), published.get()) << "a newer snapshot was replaced";
  EXPECT_NE(cache_.Get("fresh"), nullptr) << "a model newer than the list was erased";
}

TEST(ModelRefresher, ChangeBehindTheCacheIsServedWithinOneSecond) {
  MemoryContext ctx;
  ModelCache cache(MakeStoredPredictors, 200);
  ModelRefresher refresher(&cache, &ctx.store, absl::Milliseconds(50));
  ASSERT_TRUE(ctx.CreateModel(FirstOrderModel("late")).ok());
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(1);
  while (cache.Get("late") == nullptr && std::chrono::steady_clock::now() < give_up) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_NE(cache.Get("late"), nullptr) << "after " << refresher.passes() << " refreshes";
  ASSERT_TRUE(ctx.store.DeleteModel("late").ok());
  const auto give_up_delete = std::chrono::steady_clock::now() + std::chrono::seconds(1);
  while (cache.Get("late") != nullptr && std::chrono::steady_clock::now() < give_up_delete) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_EQ(cache.Get("late"), nullptr);
}

}  // namespace
}  // namespace fmpc::testing
