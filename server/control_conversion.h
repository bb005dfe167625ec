// Control service: fmpc.v1 Predict / OptimizeMove messages ↔ core types (fmpc::History, the NMPC
// options and results of core/nmpc). The one file where control protos meet core.
//
// Every check names the field as the client sees it: "planned_inputs[0].values[2]: must be
// finite, got nan", "window.series[1]: tag 'TI-1' needs 4 values (output_order + 1), got 3",
// "overrides.prediction_horizon: must be in [1, 200], got 0".
#ifndef FMPC_SERVER_CONTROL_CONVERSION_H_
#define FMPC_SERVER_CONTROL_CONVERSION_H_

#include <Eigen/Core>

#include "absl/status/statusor.h"
#include "core/nmpc/nmpc.h"
#include "core/nmpc/predictor.h"
#include "fmpc/v1/control.pb.h"
#include "fmpc/v1/models.pb.h"

namespace fmpc {

// The rate limit of an input whose spec gives no du_max: this share of its span per sample.
inline constexpr double kDefaultMoveFractionOfSpan = 0.1;

// The wall-time cap of one OptimizeMove when the spec gives none. Far from binding on purpose:
// the iteration cap and the stall stop end a solve, so a loaded machine gives the same moves as
// an idle one; the cap (and the caller's deadline) only guard against a runaway solve.
inline constexpr double kDefaultMaxSolveTimeMs = 5000.0;

// nu × horizon plan from planned_inputs (each input tag exactly once, 1..horizon finite values,
// the last held to the end).
absl::StatusOr<Eigen::MatrixXd> PlanFromProto(
    const fmpc::v1::ModelSpec& spec,
    const google::protobuf::RepeatedPtrField<fmpc::v1::TagValues>& planned_inputs, int horizon);

// History from a caller's window (every output and input tag once, lengths n + 1 and m,
// disturbance tags with n + 1 values accepted and ignored, finite values).
absl::StatusOr<History> HistoryFromProto(const fmpc::v1::ModelSpec& spec,
                                         const fmpc::v1::Window& window);

// ny × 1 set points, each output exactly once, finite.
absl::StatusOr<Eigen::MatrixXd> SetPointsFromProto(
    const fmpc::v1::ModelSpec& spec,
    const google::protobuf::RepeatedPtrField<fmpc::v1::TagValue>& set_points);

// The set points of an OptimizeMove call: `set_points` (ny × 1, as SetPointsFromProto) or
// `trajectory` (ny × horizon: per output tag exactly once, 1 … horizon finite values, the last
// held), never both. INVALID_ARGUMENT naming the field otherwise.
absl::StatusOr<Eigen::MatrixXd> SetPointsFromRequest(
    const fmpc::v1::ModelSpec& spec,
    const google::protobuf::RepeatedPtrField<fmpc::v1::TagValue>& set_points,
    const google::protobuf::RepeatedPtrField<fmpc::v1::TagValues>& trajectory, int horizon);

// The model's NMPC defaults with the call's overrides, converted from the proto's scaled
// weights to the core's engineering-unit weights (Q_eng = Q / span², R_eng = R / span²).
absl::StatusOr<NmpcOptions> NmpcOptionsFromProto(const fmpc::v1::ModelSpec& spec,
                                                 const fmpc::v1::NmpcOverrides& overrides,
                                                 int max_horizon);

// Predictions (ny × N) → one TagValues per output, in model order.
void OutputsToProto(const fmpc::v1::ModelSpec& spec, const Eigen::MatrixXd& prediction,
                    google::protobuf::RepeatedPtrField<fmpc::v1::TagValues>* out);

void ToProto(const fmpc::v1::ModelSpec& spec, const NmpcResult& result,
             fmpc::v1::OptimizeMoveResponse* out);

}  // namespace fmpc

#endif  // FMPC_SERVER_CONTROL_CONVERSION_H_
