#include "plants/dcs/remote_nmpc_controller.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <iterator>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "fmpc/v1/control.pb.h"

namespace fmpc {
namespace {

// The server's default N0 when the stored spec leaves it at 0 (server/models_conversion).
constexpr int kServerDefaultHorizon = 10;

absl::Status AtSample(int k, const absl::Status& s) {
  return absl::Status(s.code(), absl::StrCat("sample ", k, ": ", s.message()));
}

int IndexOf(const std::vector<Tag>& tags, const std::string& name) {
  for (size_t i = 0; i < tags.size(); ++i) {
    if (tags[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

// The set point of one output: r_{k+1} … r_{k+N0} as OptimizeMoveRequest.set_point_trajectory
// (the known schedule, as the in-process NmpcController previews it), or r_k as set_points when
// there is no preview (the server takes one or the other, not both).
void AddSetPoint(fmpc::v1::OptimizeMoveRequest& request, const std::string& tag, double now,
                 const Eigen::MatrixXd& preview, int row) {
  if (preview.cols() > 0) {
    fmpc::v1::TagValues* tr = request.add_set_point_trajectory();
    tr->set_tag(tag);
    for (Eigen::Index j = 0; j < preview.cols(); ++j) tr->add_values(preview(row, j));
    return;
  }
  fmpc::v1::TagValue* sp = request.add_set_points();
  sp->set_tag(tag);
  sp->set_value(now);
}

}  // namespace

double RemoteNmpcStats::RoundTripQuantileMs(double q) const {
  if (round_trip_ms.empty()) return 0.0;
  std::vector<double> v = round_trip_ms;
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1);
  return v[static_cast<size_t>(std::llround(pos))];
}

RemoteNmpcController::RemoteNmpcController(RemoteNmpcOptions options, fmpc::v1::ModelSpec spec)
    : options_(std::move(options)), spec_(std::move(spec)) {
  horizon_ = spec_.nmpc().prediction_horizon() > 0 ? spec_.nmpc().prediction_horizon()
                                                   : kServerDefaultHorizon;
}

absl::StatusOr<std::unique_ptr<RemoteNmpcController>> RemoteNmpcController::Create(
    RemoteNmpcOptions options) {
  if (options.control == nullptr) return absl::InvalidArgumentError("control: must not be null");
  if (options.recorder == nullptr) {
    return absl::InvalidArgumentError("recorder: must not be null");
  }
  if (options.model.empty()) return absl::InvalidArgumentError("--model: must not be empty");
  auto context = options.control->NewContext();
  fmpc::v1::GetModelRequest request;
  request.set_name(options.model);
  fmpc::v1::Model model;
  const absl::Status s =
      FromGrpcStatus(options.control->models().GetModel(context.get(), request, &model));
  if (!s.ok()) {
    return absl::Status(s.code(), absl::StrCat("--model ", options.model, ": ", s.message()));
  }
  if (model.active_rule_set_version() == 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("--model ", options.model, ": no active rule set (run `fmpc rules rebuild ",
                     options.model, "` first)"));
  }
  auto c = std::unique_ptr<RemoteNmpcController>(
      new RemoteNmpcController(std::move(options), model.spec()));
  c->stats_.rule_set_version = model.active_rule_set_version();
  return c;
}

int RemoteNmpcController::preroll() const {
  return std::max(spec_.output_order(), spec_.input_order()) + 1;
}

std::string RemoteNmpcController::tuning_description() const {
  return absl::StrCat(
      "server model ", spec_.name(), " v", stats_.rule_set_version, " (",
      fmpc::v1::PredictorVariant_Name(spec_.predictor()), ", n=", spec_.output_order(),
      ", m=", spec_.input_order(), ", Ts=", spec_.sample_period_s(), " s; fractal {",
      spec_.fractal().ShortDebugString(), "}; nmpc {", spec_.nmpc().ShortDebugString(), "})");
}

absl::Status RemoteNmpcController::Reset(const ControllerContext& context) {
  if (context.model == nullptr)
    return absl::InvalidArgumentError("context.model: must not be null");
  outputs_.clear();
  inputs_.clear();
  for (const auto& t : spec_.outputs()) {
    const int i = IndexOf(context.model->outputs(), t.tag());
    if (i < 0) {
      return absl::InvalidArgumentError(absl::StrCat("model ", spec_.name(), ": output tag '",
                                                     t.tag(), "' is not an output of plant ",
                                                     std::string(context.model->name())));
    }
    outputs_.push_back(i);
  }
  for (const auto& t : spec_.inputs()) {
    const int i = IndexOf(context.model->inputs(), t.tag());
    if (i < 0) {
      return absl::InvalidArgumentError(absl::StrCat("model ", spec_.name(), ": input tag '",
                                                     t.tag(), "' is not an input of plant ",
                                                     std::string(context.model->name())));
    }
    inputs_.push_back(i);
  }
  const int64_t model_ts_us = std::llround(spec_.sample_period_s() * 1e6);
  const int64_t plant_ts_us = options_.recorder->TimeUs(1) - options_.recorder->TimeUs(0);
  if (model_ts_us != plant_ts_us) {
    return absl::InvalidArgumentError(absl::StrCat(
        "model ", spec_.name(), ": sample period ", spec_.sample_period_s(),
        " s differs from the scenario's ", static_cast<double>(plant_ts_us) * 1e-6, " s"));
  }
  options_.recorder->Reset(context);
  const int64_t version = stats_.rule_set_version;
  stats_ = RemoteNmpcStats();
  stats_.rule_set_version = version;
  return absl::OkStatus();
}

absl::StatusOr<Eigen::VectorXd> RemoteNmpcController::Move(const ControllerInput& input) {
  const absl::Status recorded = options_.recorder->Record(input);
  if (!recorded.ok()) return AtSample(input.k, recorded);

  fmpc::v1::OptimizeMoveRequest request;
  request.set_model(options_.model);
  for (size_t i = 0; i < outputs_.size(); ++i) {
    const int plant_row = outputs_[i];
    AddSetPoint(request, spec_.outputs(static_cast<int>(i)).tag(), input.setpoint[plant_row],
                input.setpoint_preview, plant_row);
  }
  fmpc::v1::OptimizeMoveResponse response;
  auto context = options_.control->NewContext(options_.deadline);
  const auto t0 = std::chrono::steady_clock::now();
  const absl::Status s =
      FromGrpcStatus(options_.control->control().OptimizeMove(context.get(), request, &response));
  stats_.round_trip_ms.push_back(
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  if (!s.ok()) {
    return AtSample(input.k,
                    absl::Status(s.code(), absl::StrCat("Control.OptimizeMove: ", s.message())));
  }
  const int64_t expected_end = options_.recorder->TimeUs(input.k);
  if (response.window_end_timestamp_us() != expected_end) {
    return AtSample(input.k, absl::FailedPreconditionError(absl::StrCat(
                                 "Control.OptimizeMove: the server's window ends at ",
                                 response.window_end_timestamp_us(), " µs, expected t_k = ",
                                 expected_end, " µs (the sample just ingested)")));
  }
  Eigen::VectorXd u = input.last_u;
  for (size_t i = 0; i < inputs_.size(); ++i) {
    const std::string& tag = spec_.inputs(static_cast<int>(i)).tag();
    bool found = false;
    for (const fmpc::v1::TagValue& mv : response.move()) {
      if (mv.tag() != tag) continue;
      u[inputs_[i]] = mv.value();
      found = true;
    }
    if (!found) {
      return AtSample(input.k,
                      absl::InternalError(absl::StrCat(
                          "Control.OptimizeMove: the answer has no move for input '", tag, "'")));
    }
  }
  ++stats_.moves;
  const int rung = static_cast<int>(response.summary().rung());
  if (rung >= 0 && rung < static_cast<int>(std::size(stats_.rung_count))) ++stats_.rung_count[rung];
  if (response.summary().screened()) ++stats_.screened;
  stats_.solve_ms.push_back(static_cast<double>(response.summary().solve_time_us()) * 1e-3);
  stats_.rule_set_version = response.rule_set_version();
  return u;
}

absl::Status StreamingController::Reset(const ControllerContext& context) {
  recorder_->Reset(context);
  return inner_->Reset(context);
}

absl::StatusOr<Eigen::VectorXd> StreamingController::Move(const ControllerInput& input) {
  const absl::Status recorded = recorder_->Record(input);
  if (!recorded.ok()) return AtSample(input.k, recorded);
  return inner_->Move(input);
}

}  // namespace fmpc
