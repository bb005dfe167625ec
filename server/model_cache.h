// ModelCache: the server's in-memory view of every model and its active rule set, as immutable
// snapshots. Readers (Predict, OptimizeMove) take a std::shared_ptr<const LoadedModel> under a
// short mutex and then use it without any lock: a swap (rebuild, activation, rollback, delete)
// replaces the pointer and never blocks a reader that already holds the old snapshot — the old
// one is freed when its last reader lets go.
//
// Loading (decoding BLOBs into predictors) happens outside the mutex, on a worker; only the
// pointer swap is under it. Thread-safety: every method may be called from any thread.
//
// Replicas: with several servers on one database, each keeps its own cache. A change made
// through this server is swapped in at once (Put, Reload, Erase); one made through another is
// picked up by Refresh, which the server runs every [storage] refresh_ms
// (server/model_refresher.h).
#ifndef FMPC_SERVER_MODEL_CACHE_H_
#define FMPC_SERVER_MODEL_CACHE_H_

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/synchronization/mutex.h"
#include "core/model/model_definition.h"
#include "core/nmpc/predictor.h"
#include "fmpc/v1/models.pb.h"
#include "storage/rule_set_repository.h"

namespace fmpc {

// One model with the rule set that answers for it. Immutable once published.
struct LoadedModel {
  fmpc::v1::ModelSpec spec;      // with server defaults filled in
  ModelDefinition definition;    // the spec in the model pipeline's terms (ToModelDefinition)
  int64_t rule_set_version = 0;  // 0: no active rule set
  // The ModelRecord's updated_us this snapshot was built from (0: unknown, so the next Refresh
  // reloads it).
  int64_t updated_us = 0;
  // The predictor of the active rule set (the model's variant); null when version is 0 or
  // when the set could not be loaded (then `load_error` says why).
  std::shared_ptr<const Predictor> predictor;
  // The version's least-squares ARX, the range guard's second model (the ARX rung): null when
  // the served predictor is the ARX itself or the version has none.
  std::shared_ptr<const Predictor> baseline;
  std::string load_error;
};

// What a stored rule set serves: the model's predictor and the ARX baseline beside it.
struct StoredPredictors {
  std::shared_ptr<const Predictor> served;
  std::shared_ptr<const Predictor> baseline;  // may be null
};

// Builds the predictors for a stored rule set (server/rule_set_builder.h).
using PredictorFactory = std::function<absl::StatusOr<StoredPredictors>(
    const ModelDefinition& definition, const RuleSet& rule_set)>;

class ModelCache {
 public:
  // `max_horizon`: the server's longest plan (ServerConfig.max_horizon), given to every
  // predictor it builds.
  ModelCache(PredictorFactory factory, int max_horizon)
      : factory_(std::move(factory)), max_horizon_(max_horizon) {}

  // nullptr when the model is unknown to the cache.
  std::shared_ptr<const LoadedModel> Get(const std::string& name) const;

  // Reads the model and its active rule set from `repository`, builds the predictor and swaps
  // the snapshot in. Blocking (SQLite + decoding): call from a worker. A model that no longer
  // exists is erased. A rule set that fails to decode is published with load_error set, so
  // Predict answers FAILED_PRECONDITION with the reason instead of using a stale set.
  absl::Status Reload(RuleSetRepository& repository, const std::string& name);
  // Reload for every stored model (server start).
  absl::Status LoadAll(RuleSetRepository& repository);

  // Brings the cache in line with the repository's model list: a model whose active version or
  // updated_us differs from its snapshot is reloaded, a new one is loaded, one no longer listed
  // is erased. An unchanged model keeps its snapshot, so its controllers keep their state. A
  // snapshot this process publishes while Refresh runs (Put, Reload, Erase) is newer than the
  // list and is left as it is. Blocking: call from a worker. Errors: ListModels'; a model that
  // cannot be read is skipped (retried at the next Refresh) and the first such error returned
  // after the others are done.
  absl::Status Refresh(RuleSetRepository& repository);

  // Builds a snapshot for an explicit (possibly inactive) version, without caching it.
  absl::StatusOr<std::shared_ptr<const LoadedModel>> LoadVersion(RuleSetRepository& repository,
                                                                 const std::string& name,
                                                                 int64_t version) const;

  // Publishes a snapshot built elsewhere (a rebuild that just activated its set).
  void Put(const std::string& name, std::shared_ptr<const LoadedModel> model);
  void Erase(const std::string& name);

  int size() const;
  // Every cached model with its active rule-set version (0: none), by name.
  std::vector<std::pair<std::string, int64_t>> ActiveVersions() const;

 private:
  absl::StatusOr<std::shared_ptr<const LoadedModel>> Build(RuleSetRepository& repository,
                                                           const ModelRecord& record,
                                                           int64_t version) const;
  // Publishes `model` (erases the entry when null) if the entry is still `expected` (null:
  // absent); false, changing nothing, when someone swapped it since.
  bool Replace(const std::string& name, const std::shared_ptr<const LoadedModel>& expected,
               std::shared_ptr<const LoadedModel> model);
  std::map<std::string, std::shared_ptr<const LoadedModel>> Snapshots() const;

  PredictorFactory factory_;
  int max_horizon_;
  mutable absl::Mutex mu_;
  std::map<std::string, std::shared_ptr<const LoadedModel>> models_ ABSL_GUARDED_BY(mu_);
};

// Parses a stored ModelRecord's spec bytes. INTERNAL (naming the model) if they do not parse.
absl::StatusOr<fmpc::v1::ModelSpec> ParseStoredSpec(const ModelRecord& record);

}  // namespace fmpc

#endif  // FMPC_SERVER_MODEL_CACHE_H_
