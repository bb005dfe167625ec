// The audit trail of moves on a real SQLite file: append without blocking, list newest first
// with paging, retention per model, and the trail goes with its model.
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/synchronization/notification.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "storage/sqlite_store.h"
#include "testing/store_backends.h"
#include "testing/temp_dir.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

class MoveAuditTestBase : public testing::StoreFixture {
 protected:
  void SetUp() override {
    if (!OpenNewStore("moves.db")) GTEST_SKIP() << testing::kNoPostgres;
    ASSERT_FALSE(HasFatalFailure());
    ASSERT_TRUE(store_->CreateModel("a", "spec", {}).ok());
    ASSERT_TRUE(store_->CreateModel("b", "spec", {}).ok());
  }

  // Appends and waits for the commit; returns its status.
  absl::Status Append(const std::string& model, int64_t time_us, int64_t keep) {
    absl::Notification done;
    absl::Status result;
    store_->AppendMoveAsync(model, time_us, "record " + std::to_string(time_us), keep,
                            [&](absl::Status s) {
                              result = std::move(s);
                              done.Notify();
                            });
    done.WaitForNotification();
    return result;
  }
};

// Every test below runs on both stores (PgStore/MoveAuditTest.*/sqlite and /postgresql).
class MoveAuditTest : public MoveAuditTestBase, public ::testing::WithParamInterface<std::string> {
 protected:
  std::string Backend() const override { return GetParam(); }
};

TEST_P(MoveAuditTest, NewestFirstWithRetentionPerModel) {
  for (int64_t t = 1; t <= 10; ++t) ASSERT_TRUE(Append("a", t, /*keep=*/4).ok());
  ASSERT_TRUE(Append("b", 100, /*keep=*/4).ok());
  absl::StatusOr<std::vector<StoredMove>> a = store_->ListMoves("a", 100, 0);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_EQ(a->size(), 4u);  // the newest 4 of a; b's record is b's
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ((*a)[i].time_us, static_cast<int64_t>(10 - i));
    EXPECT_EQ((*a)[i].record, "record " + std::to_string(10 - i));
    if (i > 0) {
      EXPECT_LT((*a)[i].id, (*a)[i - 1].id);
    }
  }
  absl::StatusOr<std::vector<StoredMove>> page = store_->ListMoves("a", 2, (*a)[1].id);
  ASSERT_TRUE(page.ok());
  ASSERT_EQ(page->size(), 2u);
  EXPECT_EQ((*page)[0].time_us, 8);
  EXPECT_EQ((*page)[1].time_us, 7);
  EXPECT_EQ(store_->ListMoves("b", 100, 0)->size(), 1u);
}

TEST_P(MoveAuditTest, UnknownModelsAndBadLimitsAreErrors) {
  EXPECT_EQ(Append("nope", 1, 10).code(), absl::StatusCode::kNotFound);
  absl::StatusOr<std::vector<StoredMove>> none = store_->ListMoves("nope", 10, 0);
  EXPECT_EQ(none.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(none.status().message()), HasSubstr("model: no model named 'nope'"));
  EXPECT_EQ(store_->ListMoves("a", 0, 0).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(store_->ListMoves("a", kMaxListedMoves + 1, 0).status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST_P(MoveAuditTest, DeletingTheModelDeletesItsTrail) {
  ASSERT_TRUE(Append("a", 1, 10).ok());
  ASSERT_TRUE(store_->DeleteModel("a").ok());
  ASSERT_TRUE(store_->CreateModel("a", "spec", {}).ok());
  absl::StatusOr<std::vector<StoredMove>> a = store_->ListMoves("a", 10, 0);
  ASSERT_TRUE(a.ok());
  EXPECT_TRUE(a->empty());
}

INSTANTIATE_TEST_SUITE_P(PgStore, MoveAuditTest, ::testing::ValuesIn(testing::kStoreBackends),
                         testing::BackendName);

}  // namespace
}  // namespace fmpc
