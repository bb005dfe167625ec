// The rule-set build behind Models.RebuildRuleSet and the predictor factory behind the model
// cache: the server's wiring of the model pipeline (core/model) to the historian and storage.
//
// BuildRuleSet (runs on the rebuild worker):
//   0.             the model's rebuild lock (ServiceContext::rebuild_locks), held to the end: a
//                  second rebuild of the model, on this replica or another on the same
//                  database, fails FAILED_PRECONDITION naming the replica that holds it
//   1. LOADING     historian samples of every model tag in [from_us, to_us), BAD left out
//   2. RESAMPLING  onto the Ts grid (last value held up to max_hold_s, gaps split segments)
//   3. RULES       R1 (raw) and R2 (incremental) from the segments
//   4. FRACTAL     S = τ{R2} in the model's (or the override's) similarity mode
//   5. STORING     R and S encoded, written as one new version and activated in the same
//                  transaction; then the in-memory snapshot is swapped (ModelCache::Put)
// Cancellation is polled between phases; a cancelled build writes nothing.
#ifndef FMPC_SERVER_RULE_SET_BUILDER_H_
#define FMPC_SERVER_RULE_SET_BUILDER_H_

#include <memory>

#include "absl/status/statusor.h"
#include "core/model/model_pipeline.h"
#include "core/nmpc/predictor.h"
#include "fmpc/v1/models.pb.h"
#include "server/model_cache.h"
#include "server/rebuild_worker.h"
#include "server/service_context.h"
#include "storage/rule_set_repository.h"
#include "storage/sample_store.h"

namespace fmpc {

absl::StatusOr<fmpc::v1::BuildStatistics> BuildRuleSet(
    const ServiceContext& context, const fmpc::v1::RebuildRuleSetRequest& request,
    RebuildProgressSink& sink);

// Decodes a stored rule set into the predictor the model's definition asks for and, unless that
// is the ARX, the version's ARX as the baseline (the model cache's PredictorFactory). A version
// stored without an ARX, or whose ARX does not decode, has no baseline; that is not an error.
absl::StatusOr<StoredPredictors> MakeStoredPredictors(const ModelDefinition& definition,
                                                      const RuleSet& rule_set);

// Samples per tag the orders of a new model are chosen from: the newest this many (at 1 s, more
// than a day; enough for any identification run and a bounded read).
inline constexpr int64_t kOrdersSamplesPerTag = 200'000;

// For a spec whose orders are both 0: chooses them from the newest kOrdersSamplesPerTag
// GOOD/UNCERTAIN samples of its outputs and inputs (ChooseOrdersFromHistory), writes them into
// `spec` and says how. FAILED_PRECONDITION naming the tag or the shortage when the historian
// holds too little.
absl::StatusOr<fmpc::v1::OrdersChoice> ChooseSpecOrders(const ServiceContext& context,
                                                        fmpc::v1::ModelSpec* spec);

// Appends a historian series' points to the pipeline's per-tag samples.
void AppendPoints(const TagSeries& series, TagSamples* out);

}  // namespace fmpc

#endif  // FMPC_SERVER_RULE_SET_BUILDER_H_
