// The rebuild lock as BuildRuleSet (the rebuild worker's job) takes it: a build refused while
// another holds the model, and the lease held from before the history is read until the
// version is stored, then let go whatever the outcome.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "tests/server/memory_context.h"

namespace fmpc::testing {
namespace {

using ::testing::HasSubstr;

class RebuildLockTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ctx_.IngestFirstOrderHistory(600);
    ASSERT_TRUE(ctx_.CreateModel(FirstOrderModel("loop")).ok());
  }

  // Whether the model's lock could be taken right now (taken and let go at once).
  bool LockIsFree(const std::string& model) { return ctx_.locks.TryLockRebuild(model).ok(); }

  MemoryContext ctx_;
};

TEST_F(RebuildLockTest, BuildWhileTheModelIsHeldIsRefusedNamingTheHolderAndStoresNothing) {
  absl::StatusOr<std::unique_ptr<RebuildLease>> held = ctx_.locks.TryLockRebuild("loop");
  ASSERT_TRUE(held.ok()) << held.status();
  int reports = 0;
  CallbackSink sink([&reports] { ++reports; });
  absl::StatusOr<fmpc::v1::BuildStatistics> build = ctx_.Rebuild("loop", sink);
  ASSERT_EQ(build.status().code(), absl::StatusCode::kFailedPrecondition) << build.status();
  EXPECT_THAT(std::string(build.status().message()), HasSubstr("model 'loop'"));
  EXPECT_THAT(std::string(build.status().message()), HasSubstr(kTestReplica));
  EXPECT_EQ(reports, 0) << "a refused build must not start reading the history";
  absl::StatusOr<std::vector<RuleSetInfo>> sets = ctx_.store.ListRuleSets("loop");
  ASSERT_TRUE(sets.ok());
  EXPECT_TRUE(sets->empty());

  held->reset();
  CallbackSink quiet;
  absl::StatusOr<fmpc::v1::BuildStatistics> again = ctx_.Rebuild("loop", quiet);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->rule_set_version(), 1);
}

TEST_F(RebuildLockTest, LeaseIsHeldFromTheFirstReportUntilTheVersionIsStored) {
  int reports = 0;
  int free_during_build = 0;
  CallbackSink sink([&] {
    ++reports;
    if (LockIsFree("loop")) ++free_during_build;
  });
  absl::StatusOr<fmpc::v1::BuildStatistics> build = ctx_.Rebuild("loop", sink);
  ASSERT_TRUE(build.ok()) << build.status();
  EXPECT_GT(reports, 0);
  EXPECT_EQ(free_during_build, 0) << "the model's lock was free while its build ran";
  EXPECT_TRUE(LockIsFree("loop")) << "the lease outlived the build";
  EXPECT_TRUE(LockIsFree("other-model")) << "one model's build must not lock another";
}

TEST_F(RebuildLockTest, FailedBuildLetsTheLockGo) {
  fmpc::v1::ModelSpec spec = FirstOrderModel("no-history");
  spec.mutable_outputs(0)->set_tag("y-not-ingested");
  ASSERT_TRUE(ctx_.CreateModel(spec).ok());
  CallbackSink sink;
  absl::StatusOr<fmpc::v1::BuildStatistics> build = ctx_.Rebuild("no-history", sink);
  ASSERT_FALSE(build.ok()) << "a model without history must not build";
  EXPECT_TRUE(LockIsFree("no-history"));
  EXPECT_EQ(ctx_.Rebuild("absent", sink).status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(LockIsFree("absent"));
}

}  // namespace
}  // namespace fmpc::testing
