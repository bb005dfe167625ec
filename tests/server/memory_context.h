// The services' shared context over a MemoryStore (storage/testing/memory_store.h): the real
// rule-set build (BuildRuleSet) and model cache, with no gRPC server and no database file, so a
// test can change the store behind the cache's back or hold a model's rebuild lock itself.
#ifndef FMPC_TESTS_SERVER_MEMORY_CONTEXT_H_
#define FMPC_TESTS_SERVER_MEMORY_CONTEXT_H_

#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "server/historian_conversion.h"
#include "server/model_cache.h"
#include "server/models_conversion.h"
#include "server/rebuild_worker.h"
#include "server/rule_set_builder.h"
#include "server/service_context.h"
#include "storage/rebuild_locks.h"
#include "storage/testing/memory_store.h"
#include "tests/server/test_server.h"

namespace fmpc::testing {

inline constexpr char kTestReplica[] = "replica-under-test";

// A build's progress sink that calls `on_report` at every report (empty: nothing).
class CallbackSink final : public RebuildProgressSink {
 public:
  explicit CallbackSink(std::function<void()> on_report = {}) : on_report_(std::move(on_report)) {}
  void Report(fmpc::v1::RebuildPhase, double, const std::string&) override {
    if (on_report_) on_report_();
  }
  bool Cancelled() const override { return false; }

 private:
  std::function<void()> on_report_;
};

class MemoryContext {
 public:
  MemoryContext() {
    context.samples = &store;
    context.repository = &store;
    context.rebuild_locks = &locks;
    context.models = &cache;
  }

  // FirstOrderPlantData(samples) into the store.
  void IngestFirstOrderHistory(int samples) {
    std::vector<SampleBatch> batches;
    for (fmpc::v1::IngestBatch& batch : FirstOrderPlantData(samples)) {
      batches.push_back(FromProto(&batch));
    }
    ASSERT_TRUE(store.Ingest(std::move(batches)).ok());
  }

  // Stores `spec` (with the server's defaults) as Models.CreateModel does, without the cache.
  absl::Status CreateModel(const fmpc::v1::ModelSpec& spec) {
    const fmpc::v1::ModelSpec stored = WithServerDefaults(spec);
    return store.CreateModel(stored.name(), stored.SerializeAsString(), ModelTagUnits(stored))
        .status();
  }

  // One rebuild of `model` that activates its version whatever the gate says.
  absl::StatusOr<fmpc::v1::BuildStatistics> Rebuild(const std::string& model,
                                                    RebuildProgressSink& sink) {
    fmpc::v1::RebuildRuleSetRequest request;
    request.set_model(model);
    request.set_force_activation(true);
    return BuildRuleSet(context, request, sink);
  }

  MemoryStore store;
  LocalRebuildLocks locks{kTestReplica};
  ModelCache cache{MakeStoredPredictors, 200};
  ServiceContext context;
};

}  // namespace fmpc::testing

#endif  // FMPC_TESTS_SERVER_MEMORY_CONTEXT_H_
