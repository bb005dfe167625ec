#include "plants/dcs/historian_stream.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "client/historian_import.h"
#include "core/base/status_macros.h"

namespace fmpc {

absl::StatusOr<int64_t> PlantTimeUnitUs(const PlantModel& model) {
  const std::string_view unit = model.time_unit();
  if (unit == "s") return int64_t{1'000'000};
  if (unit == "min") return int64_t{60'000'000};
  if (unit == "h") return int64_t{3'600'000'000};
  return absl::InvalidArgumentError(absl::StrCat("plant ", std::string(model.name()),
                                                 ": time unit '", std::string(unit),
                                                 "' is not one of s, min, h"));
}

absl::StatusOr<int64_t> SamplePeriodUs(const PlantModel& model, double sample_period) {
  FMPC_ASSIGN_OR_RETURN(const int64_t unit, PlantTimeUnitUs(model));
  const double us = sample_period * static_cast<double>(unit);
  const int64_t rounded = std::llround(us);
  if (!(us > 0.0) || std::abs(us - static_cast<double>(rounded)) > 1e-6 * us) {
    return absl::InvalidArgumentError(
        absl::StrCat("sample period: must be a positive whole number of microseconds, got ",
                     sample_period, " ", std::string(model.time_unit())));
  }
  return rounded;
}

int64_t NowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

int64_t FloorToGrid(int64_t t_us, int64_t ts_us) {
  int64_t q = t_us / ts_us;
  if (q * ts_us > t_us) --q;  // negative times round down too
  return q * ts_us;
}

absl::Status CheckStartOnGrid(int64_t start_us, int64_t ts_us) {
  if (FloorToGrid(start_us, ts_us) == start_us) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(
      "start_us: must be a multiple of the sample period (", ts_us, " µs), got ", start_us));
}

absl::Status CheckReachable(const Connection& connection, std::chrono::milliseconds timeout) {
  auto context = connection.NewContext(timeout);
  grpc::health::v1::HealthCheckRequest request;
  grpc::health::v1::HealthCheckResponse response;
  const grpc::Status status = connection.health().Check(context.get(), request, &response);
  const std::string& server = connection.options().server;
  if (!status.ok()) {
    const absl::Status s = FromGrpcStatus(status);
    if (absl::IsUnavailable(s) || absl::IsDeadlineExceeded(s)) {
      return absl::UnavailableError(
          absl::StrCat("server ", server, ": unreachable (", s.message(), ")"));
    }
    return absl::Status(s.code(), absl::StrCat("server ", server, ": health check: ", s.message()));
  }
  if (response.status() != grpc::health::v1::HealthCheckResponse::SERVING) {
    return absl::FailedPreconditionError(absl::StrCat("server ", server, ": not serving"));
  }
  return absl::OkStatus();
}

absl::StatusOr<int64_t> NewestTimestampUs(const Connection& historian,
                                          const std::vector<std::string>& tags) {
  auto context = historian.NewContext();
  fmpc::v1::ListTagsRequest request;
  fmpc::v1::ListTagsResponse response;
  FMPC_RETURN_IF_ERROR(
      FromGrpcStatus(historian.historian().ListTags(context.get(), request, &response)));
  int64_t newest = 0;
  for (const fmpc::v1::TagInfo& info : response.tags()) {
    if (std::find(tags.begin(), tags.end(), info.name()) != tags.end()) {
      newest = std::max(newest, info.last_timestamp_us());
    }
  }
  return newest;
}

absl::StatusOr<int64_t> StoredOrNowGridUs(const Connection& historian, const PlantModel& model,
                                          int64_t ts_us) {
  std::vector<std::string> tags;
  for (const Tag& t : model.outputs()) tags.push_back(t.name);
  for (const Tag& t : model.inputs()) tags.push_back(t.name);
  FMPC_ASSIGN_OR_RETURN(const int64_t newest, NewestTimestampUs(historian, tags));
  return std::max(FloorToGrid(NowUs(), ts_us), FloorToGrid(newest, ts_us));
}

HistorianStream::HistorianStream(const Connection* historian, const PlantModel& model,
                                 int batch_size)
    : historian_(historian), batch_size_(std::max(batch_size, 1)) {
  for (const Tag& t : model.outputs()) output_tags_.push_back(t.name);
  for (const Tag& t : model.inputs()) input_tags_.push_back(t.name);
}

void HistorianStream::Add(const std::vector<std::string>& tags, int64_t t_us,
                          const Eigen::VectorXd& v) {
  for (size_t i = 0; i < tags.size() && static_cast<Eigen::Index>(i) < v.size(); ++i) {
    fmpc::v1::Sample s;
    s.set_tag(tags[i]);
    s.set_timestamp_us(t_us);
    s.set_value(v[static_cast<Eigen::Index>(i)]);
    pending_.push_back(std::move(s));
  }
}

void HistorianStream::AddOutputs(int64_t t_us, const Eigen::VectorXd& y) {
  Add(output_tags_, t_us, y);
}

void HistorianStream::AddInputs(int64_t t_us, const Eigen::VectorXd& u) {
  Add(input_tags_, t_us, u);
}

absl::Status HistorianStream::Flush() {
  if (pending_.empty()) return absl::OkStatus();
  absl::Status status = IngestSamples(*historian_, pending_, batch_size_);
  ++ingest_calls_;
  if (!status.ok()) return status;
  samples_sent_ += static_cast<int64_t>(pending_.size());
  pending_.clear();
  return absl::OkStatus();
}

RunRecorder::RunRecorder(HistorianStream* stream, int64_t start_us, int64_t ts_us, int preroll)
    : stream_(stream), start_us_(start_us), ts_us_(ts_us), preroll_(std::max(preroll, 0)) {}

void RunRecorder::Reset(const ControllerContext& context) {
  initial_y_ = context.initial_output;
  initial_u_ = context.initial_input;
}

absl::Status RunRecorder::Record(const ControllerInput& input) {
  if (input.k == 0) {
    for (int j = preroll_; j >= 1; --j) {
      stream_->AddOutputs(TimeUs(-j), initial_y_);
      stream_->AddInputs(TimeUs(-j), initial_u_);
    }
  } else {
    stream_->AddInputs(TimeUs(input.k - 1), input.last_u);
  }
  stream_->AddOutputs(TimeUs(input.k), input.y);
  return stream_->Flush();
}

absl::Status RunRecorder::Finish(const Trajectory& tr) {
  const int n = static_cast<int>(tr.t.size()) - 1;
  if (n < 1) return absl::OkStatus();
  stream_->AddInputs(TimeUs(n - 1), tr.u.col(n - 1));
  stream_->AddOutputs(TimeUs(n), tr.y_measured.col(n));
  stream_->AddInputs(TimeUs(n), tr.u.col(n));
  return stream_->Flush();
}

}  // namespace fmpc
