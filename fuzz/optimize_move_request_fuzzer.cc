// OptimizeMove request validation: bytes → fmpc.v1.OptimizeMoveRequest → the conversions the
// control service does before queueing a solve (server/control_conversion.h). Input: byte 0
// picks the spec (fuzz_model_specs.h), the rest is the serialized request. Must never crash; what
// converts must have the model's sizes.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>

#include "fmpc/v1/control.pb.h"
#include "fuzz/fuzz_check.h"
#include "fuzz/fuzz_model_specs.h"
#include "server/control_conversion.h"

using ::fmpc::fuzz::Check;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fmpc::v1::OptimizeMoveRequest request;
  const fmpc::v1::ModelSpec* picked = fmpc::fuzz::SpecAndRequest(data, size, &request);
  if (picked == nullptr) return 0;
  const fmpc::v1::ModelSpec& spec = *picked;

  absl::StatusOr<fmpc::NmpcOptions> options =
      fmpc::NmpcOptionsFromProto(spec, request.overrides(), fmpc::fuzz::kFuzzMaxHorizon);
  if (options.ok()) {
    Check(options->horizon >= 1 && options->horizon <= fmpc::fuzz::kFuzzMaxHorizon);
    // Whatever the core then says about the options is an answer, never a crash.
    (void)options->Validate(spec.outputs_size(), spec.inputs_size());
  } else {
    Check(!options.status().message().empty());
  }
  absl::StatusOr<Eigen::MatrixXd> set_points = fmpc::SetPointsFromProto(spec, request.set_points());
  if (set_points.ok()) {
    Check(set_points->rows() == spec.outputs_size() && set_points->cols() == 1);
    Check(set_points->allFinite());
  }
  if (request.has_window()) {
    absl::StatusOr<fmpc::History> history = fmpc::HistoryFromProto(spec, request.window());
    if (history.ok()) {
      Check(history->y.rows() == spec.outputs_size() &&
            history->y.cols() == spec.output_order() + 1);
      Check(history->u.rows() == spec.inputs_size() && history->u.cols() == spec.input_order());
    }
  }
  return 0;
}
