// RebuildLocks: at most one rebuild of a model at a time, across every server on one database.
//
// A lease is held from TryLockRebuild until it is destroyed, or until the process that holds it
// dies (a PostgreSQL session lock ends with its connection, so kill -9 frees it). A second
// caller is refused at once, never queued: a rebuild takes minutes and the operator should
// know who holds the model.
//
// Thread-safety: every method may be called from any thread.
#ifndef FMPC_STORAGE_REBUILD_LOCKS_H_
#define FMPC_STORAGE_REBUILD_LOCKS_H_

#include <memory>
#include <set>
#include <string>
#include <string_view>

#include "absl/base/thread_annotations.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"

namespace fmpc {

class RebuildLease {
 public:
  virtual ~RebuildLease() = default;
  // OK while the lock is still this lease's. A lock that lives in a database session ends
  // with its connection (a database restart, a network cut) while the rebuild runs on; the
  // rebuild asks before it stores its version. FAILED_PRECONDITION when the lock is gone.
  virtual absl::Status StillHeld() { return absl::OkStatus(); }
};

class RebuildLocks {
 public:
  virtual ~RebuildLocks() = default;
  // The model's rebuild lock, or FAILED_PRECONDITION "model 'x': a rebuild is already running on
  // replica 'y'" naming the holder. The model need not exist (the rebuild itself checks).
  virtual absl::StatusOr<std::unique_ptr<RebuildLease>> TryLockRebuild(std::string_view model) = 0;
};

// A replica's name, which names the holder of its locks: 1..kMaxReplicaNameBytes of
// [A-Za-z0-9_.:-] (it must fit PostgreSQL's application_name).
inline constexpr size_t kMaxReplicaNameBytes = 63;
bool IsReplicaNameByte(char c);
// INVALID_ARGUMENT "replica_name: must be 1..63 bytes of [A-Za-z0-9_.:-], got '…'".
absl::Status ValidateReplicaName(std::string_view name);

// The refusal every implementation gives, naming the holder.
absl::Status RebuildHeldError(std::string_view model, std::string_view holder);

// The locks of one process: enough for a store that only one process may open (SQLite).
class LocalRebuildLocks final : public RebuildLocks {
 public:
  explicit LocalRebuildLocks(std::string holder) : holder_(std::move(holder)) {}
  absl::StatusOr<std::unique_ptr<RebuildLease>> TryLockRebuild(std::string_view model) override;

 private:
  class Lease;
  const std::string holder_;
  absl::Mutex mu_;
  std::set<std::string, std::less<>> held_ ABSL_GUARDED_BY(mu_);
};

}  // namespace fmpc

#endif  // FMPC_STORAGE_REBUILD_LOCKS_H_
