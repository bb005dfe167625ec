// ModelRefresher: keeps one replica's ModelCache in line with a database that other replicas
// change too, by running ModelCache::Refresh every `period` on a thread of its own, from
// construction until destruction. A model created, rebuilt, activated, rolled back or deleted
// through another replica is served here one period later at most (plus the time to load it).
//
// Failures (the database unreachable) are logged when they start and when refreshes succeed
// again, not at every period; the cache keeps serving what it holds meanwhile.
//
// Thread-safety: construct and destroy from one thread; the destructor waits for a refresh in
// progress to end, so the cache and the repository must outlive the refresher.
#ifndef FMPC_SERVER_MODEL_REFRESHER_H_
#define FMPC_SERVER_MODEL_REFRESHER_H_

#include <atomic>
#include <cstdint>
#include <thread>

#include "absl/synchronization/notification.h"
#include "absl/time/time.h"
#include "server/model_cache.h"
#include "storage/rule_set_repository.h"

namespace fmpc {

class ModelRefresher {
 public:
  ModelRefresher(ModelCache* cache, RuleSetRepository* repository, absl::Duration period);
  ~ModelRefresher();
  ModelRefresher(const ModelRefresher&) = delete;
  ModelRefresher& operator=(const ModelRefresher&) = delete;

  // Refreshes completed so far (successful or not).
  int64_t passes() const { return passes_.load(); }

 private:
  void Run();

  ModelCache* const cache_;
  RuleSetRepository* const repository_;
  const absl::Duration period_;
  std::atomic<int64_t> passes_{0};
  absl::Notification stop_;
  std::thread thread_;  // last: started once everything it reads is set
};

}  // namespace fmpc

#endif  // FMPC_SERVER_MODEL_REFRESHER_H_
