#include "storage/rebuild_locks.h"

#include <algorithm>
#include <utility>

#include "absl/strings/str_cat.h"

namespace fmpc {

bool IsReplicaNameByte(char c) {
  return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '.' || c == ':' || c == '-';
}

absl::Status ValidateReplicaName(std::string_view name) {
  if (name.empty() || name.size() > kMaxReplicaNameBytes ||
      !std::all_of(name.begin(), name.end(), IsReplicaNameByte)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "replica_name: must be 1..63 bytes of [A-Za-z0-9_.:-], got '", std::string(name), "'"));
  }
  return absl::OkStatus();
}

absl::Status RebuildHeldError(std::string_view model, std::string_view holder) {
  return absl::FailedPreconditionError(
      absl::StrCat("model '", std::string(model), "': a rebuild is already running on replica '",
                   std::string(holder), "'; wait for it to finish"));
}

class LocalRebuildLocks::Lease final : public RebuildLease {
 public:
  Lease(LocalRebuildLocks* owner, std::string model) : owner_(owner), model_(std::move(model)) {}
  ~Lease() override {
    absl::MutexLock lock(&owner_->mu_);
    owner_->held_.erase(model_);
  }

 private:
  LocalRebuildLocks* owner_;
  std::string model_;
};

absl::StatusOr<std::unique_ptr<RebuildLease>> LocalRebuildLocks::TryLockRebuild(
    std::string_view model) {
  absl::MutexLock lock(&mu_);
  if (!held_.emplace(model).second) return RebuildHeldError(model, holder_);
  return std::make_unique<Lease>(this, std::string(model));
}

}  // namespace fmpc
