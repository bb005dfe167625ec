// The model pipeline: historian samples → aligned segments → R1, R2 → S = τ{R2}, the ARX
// baseline, and the validation of both on held-out data; and from the stored encodings back to
// the predictor that serves the model, and the window it predicts from.
//
//   BuildModel              samples per tag → BuiltModel (encoded R1, S and ARX; statistics;
//                           the validation on held-out data)
//   BuildModelFromSegments  the same from segments already on the Ts grid
//   ChooseOrdersFromHistory samples per tag → the orders a new model should have (orders.h)
//   MakePredictor           BuiltModel encodings → the definition's predictor
//   WindowAt                the newest samples per tag → the History at sample k
//
// This is the one implementation the service, the experiments, the benchmarks and the tests use;
// it does no I/O (the caller reads the historian and stores the encodings).
//
// Units: samples, segments and windows are in engineering units; everything scaled stays inside.
// Thread-safety: free functions; the returned predictors are immutable and thread-safe.
#ifndef FMPC_CORE_MODEL_MODEL_PIPELINE_H_
#define FMPC_CORE_MODEL_MODEL_PIPELINE_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "core/model/model_definition.h"
#include "core/model/orders.h"
#include "core/model/validation.h"
#include "core/nmpc/predictor.h"
#include "core/timeseries/time_grid.h"

namespace fmpc {

// Stored samples of one tag, oldest first.
struct TagSamples {
  std::vector<int64_t> timestamp_us;
  std::vector<double> value;  // engineering units
  std::vector<Quality> quality;
};

// Share of the fit rows, the newest, that the choice of the network's structure is scored on.
inline constexpr double kNetworkInnerHoldout = 0.25;

// Phases of a build, in the order they run.
enum class BuildPhase : uint8_t { kResampling = 0, kRules = 1, kFractal = 2, kValidating = 3 };

// (phase, fraction of that phase in [0, 1], message for humans); returns false to cancel (the
// build then returns CANCELLED).
using BuildProgress =
    std::function<bool(BuildPhase phase, double fraction, const std::string& message)>;

struct ModelStatistics {
  int64_t raw_rule_count = 0;          // |R1|
  int64_t incremental_rule_count = 0;  // |R2|
  int64_t fractal_rule_count = 0;      // |S|, quiescent included
  int64_t quiescent_rule_count = 0;
  double fractal_dimension = 0.0;  // eq. 12 over S; NaN when undefined
  int64_t r_memory_bytes = 0;      // R1 in memory
  int64_t s_memory_bytes = 0;      // S in memory
  int64_t samples_used = 0;        // GOOD/UNCERTAIN samples read
  int64_t segments = 0;            // gap-free grid segments (before the hold-out is split off)
  int network_centers = 0;         // local models of the fitted network
  double network_anchor = 0.0;     // its anchor λ
};

// The encodings a model is served from, as stored with a rule-set version.
struct ModelEncodings {
  std::string r_blob;    // RawRuleSet::EncodeBlob (R1)
  std::string s_blob;    // EncodeFractalRuleSet (S)
  std::string arx_blob;  // EncodeArx (the ARX baseline); empty for versions built without one
  std::string lmn_blob;  // LocalModelNetwork::Encode; empty for versions built without one
  // For a kAuto definition, the kind the build chose to serve (kAuto when unknown: a version
  // stored without the choice is served by the network when it has one, else by χ{S}).
  PredictorKind served = PredictorKind::kAuto;
};

// The candidates of kAuto: the smooth level-anchored network, the paper's χ{S} (local linear)
// and the ARX baseline, last. The ARX serves unless another candidate's score on the hold-out is
// below (1 − kAutoMargin) × the ARX's; then the best of those (ties to the earlier).
inline constexpr PredictorKind kAutoCandidates[] = {
    PredictorKind::kLocalModelNetwork, PredictorKind::kLocalLinear, PredictorKind::kArx};
inline constexpr double kAutoMargin = 0.1;

// The kind that serves `definition` from `encodings`: the definition's, or for kAuto the one the
// build chose.
PredictorKind ServedKind(const ModelDefinition& definition, const ModelEncodings& encodings);

struct BuiltModel {
  ModelEncodings encodings;
  ModelStatistics statistics;
  ValidationReport validation;
};

// Resample → hold out the newest part → R1, R2, τ and the ARX on the rest → score the new
// predictor (for kAuto: every candidate, keeping the one whose worse of free-run and N0-step
// error, worst output, is least; the network when nothing is held out), the ARX and `incumbent`
// (may be null: the version being replaced) on the held-out part → encode. `samples` holds one
// entry per model tag, outputs then inputs. FAILED_PRECONDITION when the data give no rule
// ("history: ..."); CANCELLED when `progress` returns false.
absl::StatusOr<BuiltModel> BuildModel(const ModelDefinition& definition,
                                      std::span<const TagSamples> samples,
                                      const BuildProgress& progress,
                                      const Predictor* incumbent = nullptr);

// The same from segments on the Ts grid whose columns are the outputs then the inputs
// (engineering units), e.g. a simulated identification run. `progress` may be empty.
absl::StatusOr<BuiltModel> BuildModelFromSegments(const ModelDefinition& definition,
                                                  std::vector<AlignedSegment> segments,
                                                  const BuildProgress& progress = {},
                                                  const Predictor* incumbent = nullptr);

// The orders a model of the definition's tags, ranges and Ts should have (orders.h), from the
// samples of its outputs then inputs (the definition's own orders are not used).
// FAILED_PRECONDITION ("history: ...") when the samples are too few.
absl::StatusOr<OrdersChoice> ChooseOrdersFromHistory(const ModelDefinition& definition,
                                                     std::span<const TagSamples> samples,
                                                     const OrdersOptions& options = {});

// The definition's predictor from stored encodings (RAW uses R1, HYBRID R1 and S, ARX the ARX,
// the others S). DATA_LOSS / INVALID_ARGUMENT from the decoders; FAILED_PRECONDITION for an ARX
// model whose version was stored without one.
absl::StatusOr<std::shared_ptr<const Predictor>> MakePredictor(const ModelDefinition& definition,
                                                               const ModelEncodings& encodings);

// The window at sample k from the newest samples of every model tag (outputs then inputs):
// resample onto the Ts grid, k = the grid instant of the newest output sample, take
// y_{k−n} … y_k and u_{k−m} … u_{k−1}. FAILED_PRECONDITION naming the tag when there is too
// little GOOD/UNCERTAIN history. `end_us` (may be null) receives the time of sample k.
absl::StatusOr<History> WindowAt(const ModelDefinition& definition,
                                 std::span<const TagSamples> samples, int64_t* end_us);

// How far behind the newest output sample a window's samples reach, µs: the orders plus the
// hold, with a margin. Read at least this span of every tag for WindowAt.
int64_t WindowReadSpanUs(const ModelDefinition& definition);

}  // namespace fmpc

#endif  // FMPC_CORE_MODEL_MODEL_PIPELINE_H_
