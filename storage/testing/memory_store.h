// MemoryStore: an in-memory SampleStore + RuleSetRepository for unit tests of the server and
// client (no file, no durability). It follows the same contract as SqliteStore — validation,
// duplicate policies, ordering, version numbering, activation history and the error codes and
// field names of messages — which tests/storage/store_contract_test.cc checks against both.
// Open-time errors (locked, read-only, newer schema) do not apply to it.
//
// Thread-safety: every method may be called concurrently (one mutex).
#ifndef FMPC_STORAGE_TESTING_MEMORY_STORE_H_
#define FMPC_STORAGE_TESTING_MEMORY_STORE_H_

#include <cstdint>
#include <functional>
#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/synchronization/mutex.h"
#include "storage/rule_set_repository.h"
#include "storage/sample_store.h"

namespace fmpc {

class MemoryStore final : public SampleStore, public RuleSetRepository {
 public:
  MemoryStore() = default;

  absl::StatusOr<IngestResult> Ingest(std::vector<SampleBatch> batches) override;
  // Runs `done` inline (the write is "committed" at once).
  void IngestAsync(std::vector<SampleBatch> batches,
                   std::function<void(absl::StatusOr<IngestResult>)> done) override;
  absl::StatusOr<std::vector<TagSeries>> Query(const SampleQuery& query) override;
  absl::StatusOr<std::vector<TagInfo>> ListTags(std::string_view prefix) override;
  absl::Status SetTagUnit(std::string_view tag, std::string_view unit) override;

  absl::StatusOr<ModelRecord> CreateModel(std::string_view name, std::string_view spec,
                                          const std::vector<TagUnit>& tags) override;
  absl::StatusOr<ModelRecord> GetModel(std::string_view name) override;
  absl::StatusOr<std::vector<ModelRecord>> ListModels() override;
  absl::StatusOr<int64_t> DeleteModel(std::string_view name) override;
  absl::StatusOr<RuleSetInfo> AddRuleSet(std::string_view model, const NewRuleSet& set,
                                         bool activate) override;
  absl::StatusOr<std::vector<RuleSetInfo>> ListRuleSets(std::string_view model) override;
  absl::StatusOr<RuleSet> GetRuleSet(std::string_view model, int64_t version) override;
  absl::StatusOr<Activation> ActivateRuleSet(std::string_view model, int64_t version) override;
  absl::StatusOr<Activation> RollbackRuleSet(std::string_view model) override;

  // Test hook: when set, every later write fails with this status (e.g. UNAVAILABLE) and
  // changes nothing; OkStatus() clears it.
  void FailWritesWith(absl::Status status);

 private:
  struct Tag {
    std::string unit;
    int64_t created_us = 0;
    std::map<int64_t, StoredPoint> points;
  };
  struct Model {
    ModelRecord record;
    std::map<int64_t, RuleSet> rule_sets;  // By version.
    std::vector<int64_t> history;          // Activation stack; back() is active.
  };

  absl::StatusOr<Model*> FindModel(std::string_view name) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  Tag& TagFor(const std::string& name, int64_t now_us) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  absl::Mutex mu_;
  std::map<std::string, Tag, std::less<>> tags_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, Model, std::less<>> models_ ABSL_GUARDED_BY(mu_);
  absl::Status fail_writes_ ABSL_GUARDED_BY(mu_);
};

}  // namespace fmpc

#endif  // FMPC_STORAGE_TESTING_MEMORY_STORE_H_
