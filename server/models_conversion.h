// Models service: validation of ModelSpec and the server defaults filled into it, plus the
// proto ↔ core conversions of the Models service (rule-building options). The one file where
// fmpc.v1.ModelSpec meets core types.
//
// Errors name the field with its path from the request: "spec.inputs[0].range_hi: must be >
// range_lo, got 1 <= 1".
#ifndef FMPC_SERVER_MODELS_CONVERSION_H_
#define FMPC_SERVER_MODELS_CONVERSION_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "core/model/model_definition.h"
#include "fmpc/v1/models.pb.h"
#include "storage/rule_set_repository.h"

namespace fmpc {

// Server defaults written into a stored spec (the Model message returns them filled in).
inline constexpr double kDefaultEpsilon = 0.05;
inline constexpr double kDefaultEta = 1e-4;
inline constexpr double kDefaultSoftMinTemperature = 0.01;
inline constexpr int kDefaultPredictionHorizon = 10;
// Upper bound of FractalOptions.neighbors (a local fit over more representatives is no longer
// local, and its cost grows with the square of the count).
inline constexpr int kMaxNeighbors = 4096;

// Durations of a spec, seconds: sample_period_s in [kMinSamplePeriodS, kMaxDurationS] (the time
// grid counts whole µs), fractal.max_hold_s at most kMaxDurationS (about 31.7 years), so that
// no window or rebuild span overflows the grid's int64 µs arithmetic.
inline constexpr double kMinSamplePeriodS = 1e-6;
inline constexpr double kMaxDurationS = 1e9;
// Solver caps: iterations in [0, kMaxSolverIterations], time in [0, kMaxSolveTimeMs] ms, 0 =
// server default (the bounds of core's NmpcOptions::Validate, checked here with the API's names).
inline constexpr int kMaxSolverIterations = 10000;
inline constexpr double kMaxSolveTimeMs = 3.6e6;
// The finite envelope of every engineering value a call supplies for a tag (windows, planned
// inputs, set points, limits): its scaled value (v − range_lo) / (range_hi − range_lo) within
// ±kMaxScaledMagnitude. Far beyond it the rule predictors and the solver overflow to inf.
inline constexpr double kMaxScaledMagnitude = 1e6;

// A model name: 1..128 bytes of [A-Za-z0-9_.-]. `field` names it in errors.
absl::Status CheckModelName(absl::string_view name, absl::string_view field);

// INVALID_ARGUMENT naming `field` unless `value` is finite and within the envelope of `tag`.
absl::Status CheckTagValue(absl::string_view field, double value, const fmpc::v1::TagSpec& tag);

// Each entry of these lists checked on its own, named "<prefix>input_limits[i]…": a tag of the
// model, values within the envelope, and bounds that leave room (u_max > u_min, where an absent
// bound is the tag's range_lo / range_hi; y_max >= y_min).
absl::Status CheckInputLimits(
    const google::protobuf::RepeatedPtrField<fmpc::v1::InputLimits>& limits,
    const fmpc::v1::ModelSpec& spec, absl::string_view prefix);
absl::Status CheckOutputLimits(
    const google::protobuf::RepeatedPtrField<fmpc::v1::OutputLimits>& limits,
    const fmpc::v1::ModelSpec& spec, absl::string_view prefix);

// Empty, or one finite weight >= 0 per `what` (`expected` of them), named "<field>[i]".
absl::Status CheckWeights(absl::string_view field,
                          const google::protobuf::RepeatedField<double>& weights, int expected,
                          absl::string_view what);

// max_iterations in [0, kMaxSolverIterations], max_solve_time_ms in [0, kMaxSolveTimeMs].
absl::Status CheckSolverCaps(int max_iterations, double max_solve_time_ms,
                             absl::string_view prefix);

// NmpcOptions checks shared by CreateModel and OptimizeMove's merged overrides; `prefix` is
// prepended to field names ("spec.nmpc.", "overrides.").
absl::Status ValidateNmpcOptions(const fmpc::v1::NmpcOptions& options,
                                 const fmpc::v1::ModelSpec& spec, absl::string_view prefix);

// Checks every field of a spec as given by a client (zeros meaning "server default" allowed).
absl::Status ValidateModelSpec(const fmpc::v1::ModelSpec& spec);

// Replaces every "0 / UNSPECIFIED = server default" by the default itself.
fmpc::v1::ModelSpec WithServerDefaults(fmpc::v1::ModelSpec spec);

// The core model definition of a stored spec (server defaults filled in): the one place the
// proto's options become the pipeline's. `max_horizon` is the server's (ServerConfig), the
// longest plan its predictors accept. INVALID_ARGUMENT naming the core field when the spec
// cannot be built.
absl::StatusOr<ModelDefinition> ToModelDefinition(const fmpc::v1::ModelSpec& spec, int max_horizon);

// τ's similarity mode for a wire value (UNSPECIFIED and unknown values: JOINT, the default).
SimilarityMode SimilarityModeFromProto(int mode);
// Predictor variant ↔ core kind (UNSPECIFIED and unknown values read as LOCAL_LINEAR).
PredictorKind PredictorKindFromProto(fmpc::v1::PredictorVariant variant);
fmpc::v1::PredictorVariant ToProtoVariant(PredictorKind kind);

// All tags of a model: outputs, then inputs, then disturbances (model order).
std::vector<std::string> ModelTags(const fmpc::v1::ModelSpec& spec);

// Tags with units, for RuleSetRepository::CreateModel (the historian learns units from them).
std::vector<TagUnit> ModelTagUnits(const fmpc::v1::ModelSpec& spec);

// Stored → wire. INTERNAL if the stored spec bytes do not parse.
absl::Status ToProto(const ModelRecord& record, fmpc::v1::Model* out);
void ToProto(const RuleSetInfo& info, fmpc::v1::RuleSetInfo* out);
void ToProto(const RuleSetInfo& info, fmpc::v1::BuildStatistics* out);
// Core validation report → wire, with the gate's verdict; output tags from `definition`.
void ToProto(const ValidationReport& report, const GateVerdict& verdict,
             const ModelDefinition& definition, fmpc::v1::ValidationReport* out);

// Server default of ValidationOptions.holdout_fraction.
inline constexpr double kDefaultHoldoutFraction = 0.2;

}  // namespace fmpc

#endif  // FMPC_SERVER_MODELS_CONVERSION_H_
