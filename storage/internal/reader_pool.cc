#include "storage/internal/reader_pool.h"

#include <utility>

namespace fmpc::internal {

absl::StatusOr<SqliteStmt*> ReaderConnection::Stmt(std::string_view sql) {
  auto it = stmts.find(AbslView(sql));
  if (it != stmts.end()) return &it->second;
  absl::StatusOr<SqliteStmt> stmt = db.Prepare(sql);
  if (!stmt.ok()) return stmt.status();
  auto [pos, inserted] = stmts.emplace(std::string(sql), *std::move(stmt));
  return &pos->second;
}

absl::StatusOr<std::unique_ptr<ReaderPool>> ReaderPool::Open(const std::string& path, int count,
                                                             int busy_timeout_ms) {
  std::unique_ptr<ReaderPool> pool(new ReaderPool());
  for (int i = 0; i < count; ++i) {
    absl::StatusOr<SqliteDb> db = SqliteDb::Open(path, SQLITE_OPEN_READONLY, busy_timeout_ms);
    if (!db.ok()) return db.status();
    auto conn = std::make_unique<ReaderConnection>();
    conn->db = *std::move(db);
    pool->all_.push_back(std::move(conn));
  }
  absl::MutexLock lock(&pool->mu_);
  for (auto& conn : pool->all_) pool->free_.push_back(conn.get());
  return pool;
}

ReaderPool::Lease ReaderPool::Acquire() {
  absl::MutexLock lock(&mu_);
  while (free_.empty()) available_.Wait(&mu_);
  ReaderConnection* conn = free_.back();
  free_.pop_back();
  return Lease(this, conn);
}

void ReaderPool::Release(ReaderConnection* conn) {
  absl::MutexLock lock(&mu_);
  free_.push_back(conn);
  available_.Signal();
}

}  // namespace fmpc::internal
