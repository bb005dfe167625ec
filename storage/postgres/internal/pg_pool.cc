#include "storage/postgres/internal/pg_pool.h"

#include <utility>

namespace fmpc::internal {

absl::StatusOr<std::unique_ptr<PgPool>> PgPool::Create(const PgConnectInfo& info, int size) {
  std::unique_ptr<PgPool> pool(new PgPool(info));
  for (int i = 0; i < size; ++i) {
    absl::StatusOr<std::unique_ptr<PgConn>> conn = info.Connect();
    if (!conn.ok()) return conn.status();
    absl::MutexLock lock(&pool->mu_);
    pool->idle_.push_back(*std::move(conn));
  }
  return pool;
}

PgPool::Lease PgPool::Acquire() {
  std::unique_ptr<PgConn> conn;
  {
    absl::MutexLock lock(&mu_);
    mu_.Await(absl::Condition(
        +[](std::vector<std::unique_ptr<PgConn>>* idle) { return !idle->empty(); }, &idle_));
    conn = std::move(idle_.back());
    idle_.pop_back();
  }
  if (!conn->ok()) (void)conn->Reconnect();
  return Lease(this, std::move(conn));
}

void PgPool::Return(std::unique_ptr<PgConn> conn) {
  absl::MutexLock lock(&mu_);
  idle_.push_back(std::move(conn));
}

}  // namespace fmpc::internal
