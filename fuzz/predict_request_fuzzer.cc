// Predict request validation: bytes → fmpc.v1.PredictRequest → the conversions RunPredict does
// (server/control_conversion.h) against a stored model spec. Input: byte 0 picks the spec
// (fuzz_model_specs.h), the rest is the serialized request. Must never crash; a request that
// converts must give a plan and history of the model's sizes with finite values.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>

#include "fmpc/v1/control.pb.h"
#include "fuzz/fuzz_check.h"
#include "fuzz/fuzz_model_specs.h"
#include "server/control_conversion.h"

using ::fmpc::fuzz::Check;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fmpc::v1::PredictRequest request;
  const fmpc::v1::ModelSpec* picked = fmpc::fuzz::SpecAndRequest(data, size, &request);
  if (picked == nullptr) return 0;
  const fmpc::v1::ModelSpec& spec = *picked;
  // ControlService::Predict refuses a horizon outside [1, max_horizon] before converting.
  if (request.horizon() < 1 || request.horizon() > fmpc::fuzz::kFuzzMaxHorizon) return 0;

  absl::StatusOr<Eigen::MatrixXd> plan =
      fmpc::PlanFromProto(spec, request.planned_inputs(), request.horizon());
  if (!plan.ok()) {
    Check(!plan.status().message().empty());
    return 0;
  }
  Check(plan->rows() == spec.inputs_size() && plan->cols() == request.horizon());
  Check(plan->allFinite());
  if (request.has_window()) {
    absl::StatusOr<fmpc::History> history = fmpc::HistoryFromProto(spec, request.window());
    if (!history.ok()) {
      Check(!history.status().message().empty());
      return 0;
    }
    Check(history->y.rows() == spec.outputs_size() && history->y.cols() == spec.output_order() + 1);
    Check(history->u.rows() == spec.inputs_size() && history->u.cols() == spec.input_order());
    Check(history->y.allFinite() && history->u.allFinite());
  }
  // The answer path: a prediction of the right size always converts.
  const Eigen::MatrixXd prediction = Eigen::MatrixXd::Zero(spec.outputs_size(), plan->cols());
  fmpc::v1::PredictResponse response;
  fmpc::OutputsToProto(spec, prediction, response.mutable_predicted_outputs());
  Check(response.predicted_outputs_size() == spec.outputs_size());
  return 0;
}
