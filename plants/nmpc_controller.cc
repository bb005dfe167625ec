#include "plants/nmpc_controller.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "core/base/status_macros.h"

namespace fmpc {
namespace {

std::string VectorText(const Eigen::VectorXd& v) {
  std::vector<std::string> parts;
  for (Eigen::Index i = 0; i < v.size(); ++i) parts.push_back(absl::StrFormat("%.3g", v[i]));
  return absl::StrCat("[", absl::StrJoin(parts, ", "), "]");
}

std::vector<int> Iota(int n) {
  std::vector<int> v(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) v[static_cast<size_t>(i)] = i;
  return v;
}

}  // namespace

NmpcRequest ChannelRequest(const ControllerInput& input, const std::vector<int>& outputs,
                           const std::vector<int>& inputs, int horizon) {
  NmpcRequest request;
  request.history.y = input.history.y(outputs, Eigen::all);
  request.history.u = input.history.u(inputs, Eigen::all);
  request.last_input = input.last_u(inputs);
  if (input.setpoint_preview.cols() == horizon) {
    request.setpoint = input.setpoint_preview(outputs, Eigen::all);
  } else {
    request.setpoint = Eigen::MatrixXd(input.setpoint(outputs));
  }
  return request;
}

void FillInputBounds(const InputConstraints& constraints, const std::vector<int>& inputs,
                     NmpcOptions* options) {
  if (options->u_min.size() == 0) options->u_min = constraints.u_min(inputs);
  if (options->u_max.size() == 0) options->u_max = constraints.u_max(inputs);
  if (options->du_max.size() == 0) options->du_max = constraints.du_max(inputs);
}

absl::StatusOr<std::unique_ptr<NmpcController>> NmpcController::Create(
    Predictor* predictor, NmpcControllerOptions options) {
  if (predictor == nullptr) return absl::InvalidArgumentError("predictor: must not be null");
  FMPC_RETURN_IF_ERROR(options.nmpc.Validate(predictor->ny(), predictor->nu()));
  return std::unique_ptr<NmpcController>(new NmpcController(predictor, std::move(options)));
}

std::string NmpcController::tuning_description() const {
  const NmpcOptions& o = nmpc_ != nullptr ? nmpc_->options() : options_.nmpc;
  const int ny = predictor_->ny(), nu = predictor_->nu();
  const Eigen::VectorXd q = o.output_weight.size() ? o.output_weight : Eigen::VectorXd::Ones(ny);
  const Eigen::VectorXd r = o.move_weight.size() ? o.move_weight : Eigen::VectorXd::Zero(nu);
  std::string s = absl::StrCat("N0=", o.horizon, ", Nc=", o.control_horizon, ", Q=", VectorText(q),
                               ", R=", VectorText(r));
  if (o.du_max.size()) absl::StrAppend(&s, ", du_max=", VectorText(o.du_max));
  absl::StrAppend(
      &s, ", disturbance=", o.disturbance == DisturbanceModel::kBias ? "bias" : "none",
      ", hessian=",
      o.hessian == HessianApproximation::kGaussNewton ? "gauss-newton" : "limited-memory");
  if (options_.screen_ramps || options_.nmpc.screen_ramps) absl::StrAppend(&s, ", ramp screening");
  if (!options_.predictor_description.empty()) {
    absl::StrAppend(&s, "; predictor: ", options_.predictor_description);
  }
  return s;
}

absl::Status NmpcController::Reset(const ControllerContext& context) {
  if (context.model == nullptr)
    return absl::InvalidArgumentError("context.model: must not be null");
  const int ny = predictor_->ny(), nu = predictor_->nu();
  if (ny == static_cast<int>(context.controlled_outputs.size()) &&
      nu == static_cast<int>(context.manipulated_inputs.size())) {
    outputs_ = context.controlled_outputs;
    inputs_ = context.manipulated_inputs;
  } else if (ny == context.model->ny() && nu == context.model->nu()) {
    outputs_ = Iota(ny);
    inputs_ = Iota(nu);
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        "predictor: has ", ny, " outputs and ", nu, " inputs; expected the scenario's pairing (",
        context.controlled_outputs.size(), ", ", context.manipulated_inputs.size(),
        ") or the plant's (", context.model->ny(), ", ", context.model->nu(), ")"));
  }
  initial_input_ = context.initial_input;
  NmpcOptions o = options_.nmpc;
  o.screen_ramps = o.screen_ramps || options_.screen_ramps;
  const InputConstraints& c = context.constraints;
  const Eigen::Index plant_nu = context.model->nu();
  if (c.u_min.size() != plant_nu || c.u_max.size() != plant_nu || c.du_max.size() != plant_nu ||
      context.initial_input.size() != plant_nu) {
    return absl::InvalidArgumentError(absl::StrCat(
        "context: constraints and initial_input must have the plant's ", plant_nu, " inputs"));
  }
  FillInputBounds(c, inputs_, &o);
  // A whole-plant model: inputs the scenario does not manipulate stay where they started.
  for (size_t i = 0; i < inputs_.size(); ++i) {
    const int plant_input = inputs_[i];
    if (std::find(context.manipulated_inputs.begin(), context.manipulated_inputs.end(),
                  plant_input) == context.manipulated_inputs.end()) {
      o.u_min[static_cast<Eigen::Index>(i)] = context.initial_input[plant_input];
      o.u_max[static_cast<Eigen::Index>(i)] = context.initial_input[plant_input];
    }
  }
  FMPC_ASSIGN_OR_RETURN(nmpc_, Nmpc::Create(predictor_, std::move(o)));
  if (options_.on_reset) options_.on_reset();
  last_.reset();
  stats_ = NmpcControllerStats();
  return absl::OkStatus();
}

absl::StatusOr<Eigen::VectorXd> NmpcController::Move(const ControllerInput& input) {
  if (nmpc_ == nullptr) return absl::FailedPreconditionError("Move: Reset was not called");
  NmpcRequest request = ChannelRequest(input, outputs_, inputs_, nmpc_->options().horizon);
  FMPC_RETURN_IF_ERROR(predictor_->Observe(request.history));
  FMPC_ASSIGN_OR_RETURN(NmpcResult result, nmpc_->OptimizeMove(request));
  if (result.screened) ++stats_.screened_wins;
  Eigen::VectorXd u = input.last_u;
  for (size_t i = 0; i < inputs_.size(); ++i)
    u[inputs_[i]] = result.move[static_cast<Eigen::Index>(i)];
  ++stats_.moves;
  ++stats_.rung_count[static_cast<int>(result.rung) - 1];
  if (result.full_solve.termination == SolveTermination::kConverged) {
    ++stats_.converged_full_solves;
  }
  stats_.solver_iterations += result.full_solve.iterations + result.relaxed_solve.iterations;
  stats_.max_wall_time_s = std::max(stats_.max_wall_time_s, result.wall_time_s);
  last_ = std::move(result);
  return u;
}

}  // namespace fmpc
