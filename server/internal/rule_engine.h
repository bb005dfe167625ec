// The server's bridge to the rule math (core/timeseries, core/rules, core/fractal), kept in its
// own translation unit with neutral types at its boundary.
//
// Why a separate TU: it keeps the rule math's headers out of the storage- and proto-facing
// handlers. Storage-facing code (rule_set_builder.cc, control_service.cc) converts historian
// points into TagPoints and calls in here; this file never sees storage headers.
//
// Units: TagPoints and History are in engineering units; everything scaled stays inside.
// Thread-safety: pure functions; the returned predictors are immutable and thread-safe.
#ifndef FMPC_SERVER_INTERNAL_RULE_ENGINE_H_
#define FMPC_SERVER_INTERNAL_RULE_ENGINE_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/nmpc/predictor.h"
#include "fmpc/v1/models.pb.h"

namespace fmpc::internal {

// Stored samples of one tag, oldest first; quality uses the fmpc.v1.Quality numbers.
struct TagPoints {
  std::vector<int64_t> timestamp_us;
  std::vector<double> value;
  std::vector<int> quality;
};

struct BuiltRuleSet {
  std::string r_blob;  // RawRuleSet::EncodeBlob (R1)
  std::string s_blob;  // EncodeFractalRuleSet (S = τ{R2})
  int64_t raw_rule_count = 0;
  int64_t incremental_rule_count = 0;
  int64_t fractal_rule_count = 0;
  int64_t quiescent_rule_count = 0;
  double fractal_dimension = 0.0;  // NaN when undefined
  int64_t r_memory_bytes = 0;      // R1 in memory
  int64_t s_memory_bytes = 0;
  int64_t samples_used = 0;
  int64_t segments = 0;
};

// (phase, fraction in [0, 1], message) with fmpc.v1.RebuildPhase numbers; returns false to
// cancel (the build then returns CANCELLED).
using BuildProgress = std::function<bool(int phase, double fraction, const std::string& message)>;

// Resample → R1 and R2 → τ → encode. `points` holds one entry per model tag in
// outputs, inputs, disturbances order. `mode` is the fmpc.v1.SimilarityMode to use.
// FAILED_PRECONDITION when the data give no rule ("not enough usable history ...").
absl::StatusOr<BuiltRuleSet> BuildRules(const fmpc::v1::ModelSpec& spec, int mode,
                                        const std::vector<TagPoints>& points,
                                        const BuildProgress& progress);

// The predictor for the spec's variant from stored BLOBs (RAW uses R1, HYBRID both, the others
// S). DATA_LOSS / INVALID_ARGUMENT from the decoders.
absl::StatusOr<std::shared_ptr<const Predictor>> MakeRulePredictor(
    const fmpc::v1::ModelSpec& spec, absl::string_view r_blob, absl::string_view s_blob);

// The window at sample k from historian points (outputs, inputs, disturbances order): resample
// onto the Ts grid, k = the newest grid instant at which every tag has a value, take
// y_{k−n} … y_k and u_{k−m} … u_{k−1}. FAILED_PRECONDITION naming the tag when there is too
// little GOOD/UNCERTAIN history. `end_us` receives the time of sample k.
absl::StatusOr<History> WindowFromPoints(const fmpc::v1::ModelSpec& spec,
                                         const std::vector<TagPoints>& points, int64_t* end_us);

// Samples per tag to read for a window (enough grid periods to cover the orders plus holds).
int64_t WindowReadSpanUs(const fmpc::v1::ModelSpec& spec);

}  // namespace fmpc::internal

#endif  // FMPC_SERVER_INTERNAL_RULE_ENGINE_H_
