// A small pool of read-only connections for queries (samples, latest windows, models, rule
// sets). Connections are opened SQLITE_OPEN_READONLY, so they can never write or checkpoint the
// WAL; in WAL mode a reader sees every transaction committed before its read began, which gives
// read-your-writes once the writer has acknowledged.
//
// Thread-safety: Acquire from any thread; a Lease is used by one thread and returned on
// destruction. Acquire blocks while every connection is leased.
#ifndef FMPC_STORAGE_INTERNAL_READER_POOL_H_
#define FMPC_STORAGE_INTERNAL_READER_POOL_H_

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/container/flat_hash_map.h"
#include "absl/container/node_hash_map.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "storage/internal/sqlite.h"

namespace fmpc::internal {

struct ReaderConnection {
  SqliteDb db;
  // Node map: the pointers Stmt() returns stay valid when more statements are added.
  absl::node_hash_map<std::string, SqliteStmt> stmts;

  // Prepared once per SQL text; reset every use (ScopedReset) so no read transaction lingers.
  absl::StatusOr<SqliteStmt*> Stmt(std::string_view sql);
  ~ReaderConnection() { stmts.clear(); }  // Statements before the connection.
};

class ReaderPool {
 public:
  // Opens `count` read-only connections to an existing WAL database.
  static absl::StatusOr<std::unique_ptr<ReaderPool>> Open(const std::string& path, int count,
                                                          int busy_timeout_ms);

  class Lease {
   public:
    Lease(ReaderPool* pool, ReaderConnection* conn) : pool_(pool), conn_(conn) {}
    ~Lease() { pool_->Release(conn_); }
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    ReaderConnection* operator->() const { return conn_; }
    ReaderConnection& operator*() const { return *conn_; }

   private:
    ReaderPool* pool_;
    ReaderConnection* conn_;
  };

  Lease Acquire();

 private:
  ReaderPool() = default;
  void Release(ReaderConnection* conn);

  std::vector<std::unique_ptr<ReaderConnection>> all_;
  absl::Mutex mu_;
  std::vector<ReaderConnection*> free_ ABSL_GUARDED_BY(mu_);
  absl::CondVar available_;
};

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_INTERNAL_READER_POOL_H_
