// RebuildLocks as the stores give them: one lease per model, a second caller refused at once
// naming the holder, the model free again when the lease goes. PgStore's locks, shared by the
// replicas, are tested with PgStore.
#include "storage/rebuild_locks.h"

#include <memory>
#include <string>
#include <thread>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "storage/sqlite_store.h"
#include "testing/temp_dir.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

// The contract, on any RebuildLocks whose holder is called `holder`.
void ExpectOneLeasePerModel(RebuildLocks& locks, const std::string& holder) {
  absl::StatusOr<std::unique_ptr<RebuildLease>> first = locks.TryLockRebuild("loop-1");
  ASSERT_TRUE(first.ok()) << first.status();
  absl::StatusOr<std::unique_ptr<RebuildLease>> second = locks.TryLockRebuild("loop-1");
  ASSERT_EQ(second.status().code(), absl::StatusCode::kFailedPrecondition) << second.status();
  EXPECT_THAT(
      std::string(second.status().message()),
      HasSubstr("model 'loop-1': a rebuild is already running on replica '" + holder + "'"));
  // Another model is not held by it, and the model is free again once the lease goes.
  EXPECT_TRUE(locks.TryLockRebuild("loop-2").ok());
  first->reset();
  EXPECT_TRUE(locks.TryLockRebuild("loop-1").ok());
}

TEST(LocalRebuildLocks, OneLeasePerModelRefusingNamesTheHolder) {
  LocalRebuildLocks locks("fmpc-a");
  ExpectOneLeasePerModel(locks, "fmpc-a");
}

TEST(LocalRebuildLocks, RefusalDoesNotWaitForTheHolder) {
  LocalRebuildLocks locks("fmpc-a");
  absl::StatusOr<std::unique_ptr<RebuildLease>> held = locks.TryLockRebuild("loop");
  ASSERT_TRUE(held.ok());
  // From another thread, as a second rebuild would ask: refused while held, never blocked.
  absl::Status refused;
  std::thread([&] { refused = locks.TryLockRebuild("loop").status(); }).join();
  EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition);
}

TEST(SqliteStore, RebuildLocksHoldOneLeasePerModel) {
  testing::TempDir dir;
  SqliteStoreOptions options;
  options.path = dir.File("fmpc.db");
  absl::StatusOr<std::unique_ptr<SqliteStore>> store = SqliteStore::Open(options);
  ASSERT_TRUE(store.ok()) << store.status();
  ExpectOneLeasePerModel(**store, "this server");
}

}  // namespace
}  // namespace fmpc
