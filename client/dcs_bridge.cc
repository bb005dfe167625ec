#include "client/dcs_bridge.h"

#include <google/protobuf/util/json_util.h>

#include <cmath>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "client/historian_import.h"
#include "client/timestamp.h"
#include "core/base/status_macros.h"
#include "fmpc/v1/control.grpc.pb.h"
#include "fmpc/v1/models.grpc.pb.h"
#include "proto/proto_json.h"

namespace fmpc {
namespace {

struct ModelTags {
  int64_t ts_us = 0;
  std::vector<std::string> outputs, inputs, disturbances;
};

absl::StatusOr<ModelTags> ReadModelTags(const Connection& c, const std::string& name) {
  fmpc::v1::GetModelRequest request;
  request.set_name(name);
  fmpc::v1::Model model;
  auto context = c.NewContext();
  FMPC_RETURN_IF_ERROR(FromGrpcStatus(c.models().GetModel(context.get(), request, &model)));
  ModelTags tags;
  tags.ts_us = std::llround(model.spec().sample_period_s() * 1e6);
  if (tags.ts_us <= 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("model ", name, ": sample_period_s ", model.spec().sample_period_s()));
  }
  for (const auto& t : model.spec().outputs()) tags.outputs.push_back(t.tag());
  for (const auto& t : model.spec().inputs()) tags.inputs.push_back(t.tag());
  for (const auto& t : model.spec().disturbances()) tags.disturbances.push_back(t.tag());
  return tags;
}

bool IsIn(const std::vector<std::string>& v, const std::string& s) {
  for (const std::string& x : v) {
    if (x == s) return true;
  }
  return false;
}

class Bridge {
 public:
  Bridge(const Connection* c, const BridgeOptions* o, ModelTags tags)
      : c_(c), o_(o), tags_(std::move(tags)), set_points_(o->set_points) {}

  fmpc::v1::LoopAnswer Answer(int64_t line_number, const std::string& line) {
    fmpc::v1::LoopAnswer answer;
    answer.set_line(line_number);
    const absl::Status s = Step(line, &answer);
    if (!s.ok()) {
      answer.set_hold(true);
      answer.clear_move();
      answer.set_error(absl::StrCat(absl::StatusCodeToString(s.code()), ": ", s.message()));
    }
    return answer;
  }

 private:
  absl::Status Step(const std::string& line, fmpc::v1::LoopAnswer* answer) {
    FMPC_ASSIGN_OR_RETURN(const fmpc::v1::LoopSample sample, ParseLoopSample(line));
    FMPC_ASSIGN_OR_RETURN(const int64_t t, GridInstant(sample));
    answer->set_time_us(t);
    answer->set_time(FormatTimestampUs(t));
    if (t <= last_t_) {
      return absl::InvalidArgumentError(absl::StrCat("time: ", FormatTimestampUs(t),
                                                     " is not a sample period after the "
                                                     "previous line's ",
                                                     FormatTimestampUs(last_t_)));
    }
    FMPC_RETURN_IF_ERROR(CheckValues(sample));
    for (const auto& [tag, value] : sample.set_points()) {
      if (!IsIn(tags_.outputs, tag)) {
        return absl::InvalidArgumentError(
            absl::StrCat("set_points: '", tag, "' is not an output of model ", o_->model));
      }
      set_points_[tag] = value;
    }
    FMPC_RETURN_IF_ERROR(Store(sample, t));
    last_t_ = t;
    return Move(t, answer);
  }

  // The nearest grid instant: a DCS clock that jitters by less than Ts/2 lands on its sample.
  absl::StatusOr<int64_t> GridInstant(const fmpc::v1::LoopSample& sample) const {
    int64_t t = sample.time_us();
    if (t == 0 && !sample.time().empty()) {
      FMPC_ASSIGN_OR_RETURN(t, ParseTimestampUs(sample.time(), "time"));
    }
    if (t == 0) t = absl::ToUnixMicros(absl::Now());
    if (t < tags_.ts_us) return absl::InvalidArgumentError("time_us: before the first sample");
    return (t + tags_.ts_us / 2) / tags_.ts_us * tags_.ts_us;
  }

  absl::Status CheckValues(const fmpc::v1::LoopSample& sample) const {
    for (const auto* list : {&tags_.outputs, &tags_.inputs, &tags_.disturbances}) {
      for (const std::string& tag : *list) {
        if (!sample.values().contains(tag)) {
          return absl::InvalidArgumentError(
              absl::StrCat("values: no value for tag '", tag, "' of model ", o_->model));
        }
      }
    }
    for (const auto& [tag, value] : sample.values()) {
      if (!std::isfinite(value)) {
        return absl::InvalidArgumentError(absl::StrCat("values.", tag, ": not a finite number"));
      }
    }
    return absl::OkStatus();
  }

  absl::Status Store(const fmpc::v1::LoopSample& sample, int64_t t) const {
    std::vector<fmpc::v1::Sample> samples;
    for (const auto& [tag, value] : sample.values()) {
      fmpc::v1::Sample& s = samples.emplace_back();
      s.set_tag(tag);
      s.set_timestamp_us(IsIn(tags_.inputs, tag) ? t - tags_.ts_us : t);
      s.set_value(value);
    }
    return IngestSamples(*c_, samples);
  }

  absl::Status Move(int64_t t, fmpc::v1::LoopAnswer* answer) const {
    fmpc::v1::OptimizeMoveRequest request;
    request.set_model(o_->model);
    for (const std::string& tag : tags_.outputs) {
      const auto sp = set_points_.find(tag);
      if (sp == set_points_.end()) {
        return absl::InvalidArgumentError(absl::StrCat("set_points: no set point for output '", tag,
                                                       "' (on a line or with --setpoint)"));
      }
      fmpc::v1::TagValue* v = request.add_set_points();
      v->set_tag(tag);
      v->set_value(sp->second);
    }
    if (o_->horizon > 0) request.mutable_overrides()->set_prediction_horizon(o_->horizon);
    fmpc::v1::OptimizeMoveResponse r;
    auto context = c_->NewContext();
    FMPC_RETURN_IF_ERROR(FromGrpcStatus(c_->control().OptimizeMove(context.get(), request, &r)));
    if (r.window_end_timestamp_us() != t) {
      return absl::FailedPreconditionError(
          absl::StrCat("the server's window ends at ",
                       FormatTimestampUs(r.window_end_timestamp_us()), ", not at this sample"));
    }
    for (const auto& m : r.move()) (*answer->mutable_move())[m.tag()] = m.value();
    answer->set_status(fmpc::v1::SolverStatus_Name(r.summary().status()));
    answer->set_rung(fmpc::v1::FallbackRung_Name(r.summary().rung()));
    answer->set_iterations(r.summary().iterations());
    answer->set_message(r.summary().message());
    answer->set_rule_set_version(r.rule_set_version());
    answer->set_coverage(r.coverage_size() > 0 ? r.coverage(0) : 0.0);
    bool unknown = r.out_of_range_steps() > 0;
    for (double c : r.coverage()) unknown = unknown || c <= 0.0;
    answer->set_extrapolated(unknown);
    for (const auto& d : r.estimated_disturbance()) {
      (*answer->mutable_estimated_disturbance())[d.tag()] = d.value();
    }
    return absl::OkStatus();
  }

  const Connection* c_;
  const BridgeOptions* o_;
  const ModelTags tags_;
  std::map<std::string, double> set_points_;
  int64_t last_t_ = std::numeric_limits<int64_t>::min();
};

template <typename Message>
absl::StatusOr<Message> FromJsonLine(const std::string& line) {
  if (line.find_first_not_of(" \t\r") == std::string::npos) {
    return absl::InvalidArgumentError("line: empty (one JSON object per line)");
  }
  Message m;
  const auto status = google::protobuf::util::JsonStringToMessage(line, &m);
  if (!status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("line: not a ", Message::descriptor()->name(),
                                                   ": ",
                                                   std::string(status.message()).substr(0, 200)));
  }
  return m;
}

}  // namespace

std::string LoopAnswerLine(const fmpc::v1::LoopAnswer& answer) { return ToProtoJson(answer); }
std::string LoopSampleLine(const fmpc::v1::LoopSample& sample) { return ToProtoJson(sample); }

absl::StatusOr<fmpc::v1::LoopSample> ParseLoopSample(const std::string& line) {
  return FromJsonLine<fmpc::v1::LoopSample>(line);
}

absl::StatusOr<fmpc::v1::LoopAnswer> ParseLoopAnswer(const std::string& line) {
  return FromJsonLine<fmpc::v1::LoopAnswer>(line);
}

absl::StatusOr<BridgeSummary> RunDcsBridge(const Connection& connection,
                                           const BridgeOptions& options, std::istream& in,
                                           std::ostream& out) {
  FMPC_ASSIGN_OR_RETURN(ModelTags tags, ReadModelTags(connection, options.model));
  Bridge bridge(&connection, &options, std::move(tags));
  BridgeSummary summary;
  std::string line;
  while (std::getline(in, line)) {
    const fmpc::v1::LoopAnswer answer = bridge.Answer(++summary.lines, line);
    if (!answer.hold()) ++summary.moves;
    out << LoopAnswerLine(answer) << '\n';
    out.flush();
    if (!out) return absl::DataLossError("output: closed; the answer could not be written");
  }
  return summary;
}

}  // namespace fmpc
