// A fixed set of connections handed out one caller at a time. A connection found broken (the
// database restarted) is re-opened before it is handed out; if that fails the caller gets it
// anyway and its first statement fails UNAVAILABLE, so a call never waits on a dead server.
//
// Thread-safety: Acquire may be called from any thread.
#ifndef FMPC_STORAGE_POSTGRES_INTERNAL_PG_POOL_H_
#define FMPC_STORAGE_POSTGRES_INTERNAL_PG_POOL_H_

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "absl/time/time.h"
#include "storage/postgres/internal/pg.h"

namespace fmpc::internal {

struct PgConnectInfo {
  std::string conninfo;
  std::string application_name;
  absl::Duration timeout = absl::Seconds(10);

  absl::StatusOr<std::unique_ptr<PgConn>> Connect() const {
    return PgConn::Connect(conninfo, application_name, timeout);
  }
};

class PgPool {
 public:
  // Opens `size` connections now, so that a wrong URL fails at start, not at the first call.
  static absl::StatusOr<std::unique_ptr<PgPool>> Create(const PgConnectInfo& info, int size);

  class Lease {
   public:
    Lease(PgPool* pool, std::unique_ptr<PgConn> conn) : pool_(pool), conn_(std::move(conn)) {}
    ~Lease() {
      if (conn_ != nullptr) pool_->Return(std::move(conn_));
    }
    Lease(Lease&&) = default;
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    PgConn* operator->() const { return conn_.get(); }
    PgConn& operator*() const { return *conn_; }

   private:
    PgPool* pool_;
    std::unique_ptr<PgConn> conn_;
  };

  Lease Acquire();
  const PgConnectInfo& info() const { return info_; }

 private:
  explicit PgPool(PgConnectInfo info) : info_(std::move(info)) {}
  void Return(std::unique_ptr<PgConn> conn);

  const PgConnectInfo info_;
  absl::Mutex mu_;
  std::vector<std::unique_ptr<PgConn>> idle_ ABSL_GUARDED_BY(mu_);
};

// Runs `f(conn)` on a pooled connection. A connection the database dropped while idle (a restart)
// is only seen at its first use: when `f` failed on a connection found broken before the server
// had answered any of its statements, nothing of it ran, and it runs once more on a fresh
// connection. Once a statement was answered it is never repeated (a COMMIT may have happened).
template <typename F>
auto WithConnection(PgPool& pool, F&& f) -> decltype(f(std::declval<PgConn&>())) {
  PgPool::Lease conn = pool.Acquire();
  const int64_t before = conn->answered();
  auto result = f(*conn);
  if (!result.ok() && !conn->ok() && conn->answered() == before && conn->Reconnect().ok()) {
    result = f(*conn);
  }
  return result;
}

}  // namespace fmpc::internal

#endif  // FMPC_STORAGE_POSTGRES_INTERNAL_PG_POOL_H_
