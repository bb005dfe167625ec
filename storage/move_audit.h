// The audit trail of control moves: every answered OptimizeMove, as opaque bytes (the server's
// serialized record) under the model and the time, the newest few per model kept.
//
// Thread-safety: implementations are safe to call from any thread.
#ifndef FMPC_STORAGE_MOVE_AUDIT_H_
#define FMPC_STORAGE_MOVE_AUDIT_H_

#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace fmpc {

struct StoredMove {
  int64_t id = 0;       // increasing with insertion within a database
  int64_t time_us = 0;  // as given to AppendMoveAsync
  std::string record;   // as given to AppendMoveAsync
};

inline constexpr int64_t kMaxListedMoves = 10'000;

class MoveAudit {
 public:
  virtual ~MoveAudit() = default;

  // Queues the record without blocking and commits it with the next write group; afterwards the
  // model keeps only its `keep_per_model` (>= 1) newest records. `done` (may be empty) runs
  // once with the commit's status: NOT_FOUND for an unknown model, RESOURCE_EXHAUSTED when the
  // writer queue is full (the record is then dropped), else the commit's own status.
  virtual void AppendMoveAsync(std::string_view model, int64_t time_us, std::string record,
                               int64_t keep_per_model, std::function<void(absl::Status)> done) = 0;

  // The model's records newest first: at most `limit` (in [1, kMaxListedMoves]) with
  // id < `before_id` (0 = no bound). NOT_FOUND for an unknown model ("model: no model named …").
  virtual absl::StatusOr<std::vector<StoredMove>> ListMoves(std::string_view model, int64_t limit,
                                                            int64_t before_id) = 0;
};

}  // namespace fmpc

#endif  // FMPC_STORAGE_MOVE_AUDIT_H_
