#include "bench/server/load_generator.h"

#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"

namespace fmpc {
namespace {

using Clock = std::chrono::steady_clock;

std::string CodeName(grpc::StatusCode code) {
  return absl::StatusCodeToString(static_cast<absl::StatusCode>(code));
}

// The result of one call as the thread loop sees it: a gRPC failure or an application-level
// failure (NOT_SERVING, REJECTED) both count as errors under their code name.
struct CallOutcome {
  BenchRpc rpc = BenchRpc::kHealth;
  bool ok = true;
  std::string code;
  std::string message;
  std::int64_t samples = 0;
};

CallOutcome FromGrpc(const grpc::Status& status) {
  CallOutcome out;
  if (!status.ok()) {
    out.ok = false;
    out.code = CodeName(status.error_code());
    out.message = status.error_message();
  }
  return out;
}

// One thread's request state; Call() is one blocking call.
class CallMaker {
 public:
  virtual ~CallMaker() = default;
  virtual CallOutcome Call(grpc::ClientContext* context) = 0;
};

class HealthCall final : public CallMaker {
 public:
  explicit HealthCall(std::shared_ptr<grpc::Channel> channel)
      : stub_(grpc::health::v1::Health::NewStub(channel)) {}
  CallOutcome Call(grpc::ClientContext* context) override {
    grpc::health::v1::HealthCheckResponse response;
    CallOutcome out = FromGrpc(stub_->Check(context, request_, &response));
    out.rpc = BenchRpc::kHealth;
    if (out.ok && response.status() != grpc::health::v1::HealthCheckResponse::SERVING) {
      out.ok = false;
      out.code = "NOT_SERVING";
      out.message = "health: server answered a status other than SERVING";
    }
    return out;
  }

 private:
  std::unique_ptr<grpc::health::v1::Health::Stub> stub_;
  grpc::health::v1::HealthCheckRequest request_;
};

class IngestCall final : public CallMaker {
 public:
  IngestCall(std::shared_ptr<grpc::Channel> channel, const LoadOptions& options, int thread,
             std::int64_t base_us)
      : stub_(fmpc::v1::Historian::NewStub(channel)),
        stride_(options.clients),
        offset_(base_us + thread),
        next_index_(static_cast<std::size_t>(options.ingest_tags), 0) {
    batch_.set_duplicate_policy(fmpc::v1::DUPLICATE_POLICY_REPLACE);
    for (int i = 0; i < options.batch; ++i) {
      fmpc::v1::Sample* sample = batch_.add_samples();
      sample->set_tag(absl::StrCat("fmpc_bench.ingest.", i % options.ingest_tags));
    }
  }

  CallOutcome Call(grpc::ClientContext* context) override {
    const std::size_t tags = next_index_.size();
    for (int i = 0; i < batch_.samples_size(); ++i) {
      std::int64_t& k = next_index_[static_cast<std::size_t>(i) % tags];
      fmpc::v1::Sample* sample = batch_.mutable_samples(i);
      sample->set_timestamp_us(offset_ + k * stride_);
      // A slow ramp-and-wrap, finite and cheap: the value does not matter to the writer.
      sample->set_value(300.0 + 0.01 * static_cast<double>(k % 1000));
      ++k;
    }
    fmpc::v1::IngestResponse response;
    std::unique_ptr<grpc::ClientWriter<fmpc::v1::IngestBatch>> writer =
        stub_->Ingest(context, &response);
    writer->Write(batch_);
    writer->WritesDone();
    CallOutcome out = FromGrpc(writer->Finish());
    out.rpc = BenchRpc::kIngest;
    if (!out.ok) return out;
    out.samples = response.accepted() + response.replaced();
    if (out.samples != batch_.samples_size()) {
      out.ok = false;
      out.code = "REJECTED";
      out.message = absl::StrCat(
          "ingest: ", response.rejected(), " of ", batch_.samples_size(), " samples rejected",
          response.errors_size() > 0 ? absl::StrCat(", first: ", response.errors(0).message())
                                     : std::string());
    }
    return out;
  }

 private:
  std::unique_ptr<fmpc::v1::Historian::Stub> stub_;
  fmpc::v1::IngestBatch batch_;
  std::int64_t stride_;
  std::int64_t offset_;
  std::vector<std::int64_t> next_index_;  // per tag: samples written so far by this thread
};

// One unary Control call repeated with the same request.
template <typename Request, typename Response,
          grpc::Status (fmpc::v1::Control::Stub::*kMethod)(grpc::ClientContext*, const Request&,
                                                           Response*),
          BenchRpc kRpc>
class ControlCall final : public CallMaker {
 public:
  ControlCall(std::shared_ptr<grpc::Channel> channel, Request request)
      : stub_(fmpc::v1::Control::NewStub(channel)), request_(std::move(request)) {}
  CallOutcome Call(grpc::ClientContext* context) override {
    Response response;
    CallOutcome out = FromGrpc(((*stub_).*kMethod)(context, request_, &response));
    out.rpc = kRpc;
    return out;
  }

 private:
  std::unique_ptr<fmpc::v1::Control::Stub> stub_;
  Request request_;
};

using PredictCall = ControlCall<fmpc::v1::PredictRequest, fmpc::v1::PredictResponse,
                                &fmpc::v1::Control::Stub::Predict, BenchRpc::kPredict>;
using OptimizeCall = ControlCall<fmpc::v1::OptimizeMoveRequest, fmpc::v1::OptimizeMoveResponse,
                                 &fmpc::v1::Control::Stub::OptimizeMove, BenchRpc::kOptimize>;

// Ingest, Predict and OptimizeMove on one channel, in a fixed cycle of the weights.
class MixCall final : public CallMaker {
 public:
  MixCall(std::vector<std::unique_ptr<CallMaker>> parts, const int weights[3], int offset) {
    for (std::size_t p = 0; p < parts.size(); ++p) {
      for (int w = 0; w < weights[p]; ++w) cycle_.push_back(parts[p].get());
    }
    parts_ = std::move(parts);
    next_ = static_cast<std::size_t>(offset) % cycle_.size();
  }
  CallOutcome Call(grpc::ClientContext* context) override {
    CallMaker* maker = cycle_[next_];
    next_ = (next_ + 1) % cycle_.size();
    return maker->Call(context);
  }
  std::size_t cycle_length() const { return cycle_.size(); }

 private:
  std::vector<std::unique_ptr<CallMaker>> parts_;
  std::vector<CallMaker*> cycle_;
  std::size_t next_ = 0;
};

double Middle(const fmpc::v1::TagSpec& tag) { return 0.5 * (tag.range_lo() + tag.range_hi()); }

void AddConstantSeries(const fmpc::v1::TagSpec& tag, int length, fmpc::v1::Window* window) {
  fmpc::v1::TagValues* series = window->add_series();
  series->set_tag(tag.tag());
  for (int i = 0; i < length; ++i) series->add_values(Middle(tag));
}

// A window of constant values at the middle of every tag's range, lengths as in common.proto.
fmpc::v1::Window SyntheticWindow(const fmpc::v1::ModelSpec& spec) {
  fmpc::v1::Window window;
  for (const auto& tag : spec.outputs()) AddConstantSeries(tag, spec.output_order() + 1, &window);
  for (const auto& tag : spec.inputs()) AddConstantSeries(tag, spec.input_order(), &window);
  for (const auto& tag : spec.disturbances()) {
    AddConstantSeries(tag, spec.output_order() + 1, &window);
  }
  return window;
}

fmpc::v1::PredictRequest MakePredictRequest(const LoadOptions& options,
                                            const fmpc::v1::ModelSpec& spec) {
  fmpc::v1::PredictRequest request;
  request.set_model(options.model);
  request.set_horizon(options.horizon);
  for (const auto& tag : spec.inputs()) {
    fmpc::v1::TagValues* planned = request.add_planned_inputs();
    planned->set_tag(tag.tag());
    planned->add_values(Middle(tag));
  }
  if (options.window_from_request) *request.mutable_window() = SyntheticWindow(spec);
  return request;
}

fmpc::v1::OptimizeMoveRequest MakeOptimizeRequest(const LoadOptions& options,
                                                  const fmpc::v1::ModelSpec& spec) {
  fmpc::v1::OptimizeMoveRequest request;
  request.set_model(options.model);
  for (const auto& tag : spec.outputs()) {
    fmpc::v1::TagValue* set_point = request.add_set_points();
    set_point->set_tag(tag.tag());
    set_point->set_value(Middle(tag));
  }
  if (options.window_from_request) *request.mutable_window() = SyntheticWindow(spec);
  return request;
}

// The channel credentials of Connection::Connect (which has already validated the options and
// read the CA file once; reading it again here cannot newly fail except by a race).
absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> Credentials(const ClientOptions& o) {
  if (!o.tls && o.ca_cert_path.empty()) return grpc::InsecureChannelCredentials();
  grpc::SslCredentialsOptions ssl;
  if (!o.ca_cert_path.empty()) {
    std::ifstream in(o.ca_cert_path);
    if (!in) {
      return absl::InvalidArgumentError(
          absl::StrCat("--ca-cert: cannot read '", o.ca_cert_path, "'"));
    }
    std::stringstream pem;
    pem << in.rdbuf();
    ssl.pem_root_certs = pem.str();
  }
  return grpc::SslCredentials(ssl);
}

// A channel with its own TCP connection: gRPC otherwise shares subchannels between channels
// with equal arguments, and N "independent" clients would multiplex over one connection.
std::shared_ptr<grpc::Channel> OwnChannel(const ClientOptions& o,
                                          const std::shared_ptr<grpc::ChannelCredentials>& creds) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(o.max_message_bytes);
  args.SetMaxSendMessageSize(o.max_message_bytes);
  if (!o.tls_server_name.empty()) args.SetSslTargetNameOverride(o.tls_server_name);
  args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
  return grpc::CreateCustomChannel(o.server, creds, args);
}

absl::Status ConnectAll(const std::vector<std::shared_ptr<grpc::Channel>>& channels,
                        std::chrono::milliseconds timeout) {
  for (std::size_t t = 0; t < channels.size(); ++t) {
    if (t > 0 && channels[t] == channels[t - 1]) continue;  // shared: one connection
    const auto deadline = std::chrono::system_clock::now() + timeout;
    if (!channels[t]->WaitForConnected(deadline)) {
      return absl::UnavailableError(
          absl::StrCat("client ", t, ": channel did not connect within ", timeout.count(),
                       " ms (state ", static_cast<int>(channels[t]->GetState(false)), ")"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckReachable(const Connection& connection) {
  grpc::health::v1::HealthCheckRequest request;
  grpc::health::v1::HealthCheckResponse response;
  std::unique_ptr<grpc::ClientContext> context =
      connection.NewContext(std::chrono::milliseconds(5000));
  const grpc::Status status = connection.health().Check(context.get(), request, &response);
  const std::string& server = connection.options().server;
  if (!status.ok()) {
    return absl::UnavailableError(absl::StrCat("--server: cannot reach fmpc-server at '", server,
                                               "': ", CodeName(status.error_code()), ": ",
                                               status.error_message()));
  }
  if (response.status() != grpc::health::v1::HealthCheckResponse::SERVING) {
    return absl::UnavailableError(
        absl::StrCat("--server: fmpc-server at '", server, "' is not SERVING yet"));
  }
  return absl::OkStatus();
}

absl::StatusOr<fmpc::v1::ModelSpec> FetchModel(const Connection& connection,
                                               const std::string& name) {
  fmpc::v1::GetModelRequest request;
  request.set_name(name);
  fmpc::v1::Model model;
  std::unique_ptr<grpc::ClientContext> context =
      connection.NewContext(std::chrono::milliseconds(10000));
  const grpc::Status status = connection.models().GetModel(context.get(), request, &model);
  if (status.error_code() == grpc::StatusCode::NOT_FOUND) {
    return absl::NotFoundError(absl::StrCat("--model: no model '", name, "' on the server"));
  }
  if (!status.ok()) {
    return absl::Status(
        static_cast<absl::StatusCode>(status.error_code()),
        absl::StrCat("--model: GetModel('", name, "') failed: ", status.error_message()));
  }
  if (model.active_rule_set_version() == 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("--model: model '", name, "' has no active rule set (rebuild it first)"));
  }
  return model.spec();
}

// What one thread measured.
struct ThreadTally {
  LatencyHistogram latency;
  std::int64_t ok_calls = 0;
  std::int64_t errors = 0;
  std::int64_t samples = 0;
  std::map<std::string, std::int64_t> errors_by_code;
  std::map<std::string, RpcTally> by_rpc;
  std::int64_t late_calls = 0;
  std::string first_error;
  Clock::time_point first_error_time = Clock::time_point::max();
  Clock::time_point first_start = Clock::time_point::max();  // of the first recorded call
  Clock::time_point last_end{};
};

void RunThread(CallMaker& maker, const Connection& connection, std::chrono::milliseconds timeout,
               bool per_rpc, Clock::time_point measure_start, Clock::time_point measure_end,
               ThreadTally& tally) {
  while (true) {
    const Clock::time_point t0 = Clock::now();
    if (t0 >= measure_end) break;
    std::unique_ptr<grpc::ClientContext> context = connection.NewContext(timeout);
    const CallOutcome outcome = maker.Call(context.get());
    const Clock::time_point t1 = Clock::now();
    if (t0 < measure_start) continue;  // warm-up
    tally.first_start = std::min(tally.first_start, t0);
    tally.last_end = t1;
    const std::int64_t us = std::chrono::duration_cast<std::chrono::microseconds>(t1 - t0).count();
    if (t1 - t0 > timeout + std::chrono::seconds(1)) ++tally.late_calls;
    if (per_rpc) {
      RpcTally& r = tally.by_rpc[std::string(BenchRpcName(outcome.rpc))];
      if (outcome.ok) {
        ++r.ok_calls;
        r.latency.Record(us);
      } else {
        ++r.errors;
      }
    }
    if (outcome.ok) {
      ++tally.ok_calls;
      tally.samples += outcome.samples;
      tally.latency.Record(us);
    } else {
      ++tally.errors;
      ++tally.errors_by_code[outcome.code];
      if (tally.first_error.empty()) {
        tally.first_error = absl::StrCat(outcome.code, ": ", outcome.message);
        tally.first_error_time = t0;
      }
    }
  }
}

Clock::duration Seconds(double s) {
  return std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
}

}  // namespace

absl::StatusOr<BenchRpc> ParseBenchRpc(absl::string_view name) {
  if (name == "health") return BenchRpc::kHealth;
  if (name == "predict") return BenchRpc::kPredict;
  if (name == "optimize") return BenchRpc::kOptimize;
  if (name == "ingest") return BenchRpc::kIngest;
  if (name == "mix") return BenchRpc::kMix;
  return absl::InvalidArgumentError(absl::StrCat(
      "--rpc: must be one of health, predict, optimize, ingest, mix, got '", name, "'"));
}

absl::string_view BenchRpcName(BenchRpc rpc) {
  switch (rpc) {
    case BenchRpc::kHealth:
      return "health";
    case BenchRpc::kPredict:
      return "predict";
    case BenchRpc::kOptimize:
      return "optimize";
    case BenchRpc::kIngest:
      return "ingest";
    case BenchRpc::kMix:
      return "mix";
  }
  return "unknown";
}

absl::StatusOr<ChannelMode> ParseChannelMode(absl::string_view name) {
  if (name == "per-thread") return ChannelMode::kPerThread;
  if (name == "shared") return ChannelMode::kShared;
  return absl::InvalidArgumentError(
      absl::StrCat("--channels: must be per-thread or shared, got '", name, "'"));
}

absl::string_view ChannelModeName(ChannelMode mode) {
  return mode == ChannelMode::kShared ? "shared" : "per-thread";
}

absl::Status ValidateRunLength(double seconds, double warmup_seconds) {
  if (!(seconds > 0.0 && seconds <= 3600.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--seconds: must be in (0, 3600], got ", seconds));
  }
  if (!(warmup_seconds >= 0.0 && warmup_seconds <= 600.0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--warmup: must be in [0, 600], got ", warmup_seconds));
  }
  return absl::OkStatus();
}

absl::Status LoadOptions::Validate() const {
  if (client.server.empty()) return absl::InvalidArgumentError("--server: must not be empty");
  if (clients < 1 || clients > 256) {
    return absl::InvalidArgumentError(
        absl::StrCat("--clients: must be in [1, 256], got ", clients));
  }
  if (absl::Status s = ValidateRunLength(seconds, warmup_seconds); !s.ok()) return s;
  if (batch < 1 || batch > 100000) {
    return absl::InvalidArgumentError(absl::StrCat("--batch: must be in [1, 100000], got ", batch));
  }
  if (ingest_tags < 1 || ingest_tags > 1000) {
    return absl::InvalidArgumentError(
        absl::StrCat("--ingest-tags: must be in [1, 1000], got ", ingest_tags));
  }
  if (horizon < 1 || horizon > 200) {
    return absl::InvalidArgumentError(
        absl::StrCat("--horizon: must be in [1, 200], got ", horizon));
  }
  if (call_timeout.count() < 1 || call_timeout.count() > 600000) {
    return absl::InvalidArgumentError(
        absl::StrCat("--timeout-ms: must be in [1, 600000], got ", call_timeout.count()));
  }
  if (rpc == BenchRpc::kMix) {
    int sum = 0;
    for (const int w : mix_weights) {
      if (w < 0 || w > 100) {
        return absl::InvalidArgumentError(
            absl::StrCat("--mix: each weight must be in [0, 100], got ", w));
      }
      sum += w;
    }
    if (sum < 1) return absl::InvalidArgumentError("--mix: at least one weight must be > 0");
  }
  const bool needs_model =
      rpc == BenchRpc::kPredict || rpc == BenchRpc::kOptimize || rpc == BenchRpc::kMix;
  if (needs_model && model.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--model: required for --rpc ", BenchRpcName(rpc)));
  }
  if (!needs_model && window_from_request) {
    return absl::InvalidArgumentError(
        "--window-from-request: only meaningful with --rpc predict or optimize");
  }
  return absl::OkStatus();
}

double LoadResult::CallsPerSecond() const {
  return elapsed_seconds > 0.0 ? static_cast<double>(ok_calls) / elapsed_seconds : 0.0;
}

double LoadResult::SamplesPerSecond() const {
  return elapsed_seconds > 0.0 ? static_cast<double>(samples) / elapsed_seconds : 0.0;
}

namespace {

// One call maker per client thread, on that thread's channel.
std::vector<std::unique_ptr<CallMaker>> MakeCallers(
    const LoadOptions& o, const fmpc::v1::ModelSpec& spec,
    const std::vector<std::shared_ptr<grpc::Channel>>& channels, std::int64_t base_us) {
  std::vector<std::unique_ptr<CallMaker>> makers;
  for (int t = 0; t < o.clients; ++t) {
    const std::shared_ptr<grpc::Channel>& channel = channels[static_cast<std::size_t>(t)];
    switch (o.rpc) {
      case BenchRpc::kHealth:
        makers.push_back(std::make_unique<HealthCall>(channel));
        break;
      case BenchRpc::kIngest:
        makers.push_back(std::make_unique<IngestCall>(channel, o, t, base_us));
        break;
      case BenchRpc::kPredict:
        makers.push_back(std::make_unique<PredictCall>(channel, MakePredictRequest(o, spec)));
        break;
      case BenchRpc::kOptimize:
        makers.push_back(std::make_unique<OptimizeCall>(channel, MakeOptimizeRequest(o, spec)));
        break;
      case BenchRpc::kMix: {
        std::vector<std::unique_ptr<CallMaker>> parts;
        parts.push_back(std::make_unique<IngestCall>(channel, o, t, base_us));
        parts.push_back(std::make_unique<PredictCall>(channel, MakePredictRequest(o, spec)));
        parts.push_back(std::make_unique<OptimizeCall>(channel, MakeOptimizeRequest(o, spec)));
        makers.push_back(std::make_unique<MixCall>(std::move(parts), o.mix_weights, t));
        break;
      }
    }
  }

  return makers;
}

// One probe call of the measured RPC: a run that could only produce errors fails here, with
// the server's own message (e.g. FAILED_PRECONDITION: not enough history for the window).
// A mix probes every RPC of its cycle (on a maker of its own, so thread 0's cycle is intact).
absl::Status Probe(const LoadOptions& o, const fmpc::v1::ModelSpec& spec,
                   const Connection& connection, CallMaker& first, std::int64_t base_us) {
  std::size_t probes = 1;
  std::unique_ptr<CallMaker> mix_prober;
  CallMaker* prober = &first;
  if (o.rpc == BenchRpc::kMix) {
    std::vector<std::unique_ptr<CallMaker>> parts;
    parts.push_back(std::make_unique<IngestCall>(connection.channel(), o, 0, base_us - 1));
    parts.push_back(
        std::make_unique<PredictCall>(connection.channel(), MakePredictRequest(o, spec)));
    parts.push_back(
        std::make_unique<OptimizeCall>(connection.channel(), MakeOptimizeRequest(o, spec)));
    auto mix = std::make_unique<MixCall>(std::move(parts), o.mix_weights, 0);
    probes = mix->cycle_length();
    mix_prober = std::move(mix);
    prober = mix_prober.get();
  }
  for (std::size_t p = 0; p < probes; ++p) {
    std::unique_ptr<grpc::ClientContext> context = connection.NewContext(o.call_timeout);
    const CallOutcome probe = prober->Call(context.get());
    if (!probe.ok) {
      // Map the code name back: gRPC codes keep their number; NOT_SERVING / REJECTED are the
      // server refusing the work, a failed precondition of the run.
      absl::StatusCode mapped = absl::StatusCode::kFailedPrecondition;
      for (int c = 1; c <= 16; ++c) {
        if (CodeName(static_cast<grpc::StatusCode>(c)) == probe.code) {
          mapped = static_cast<absl::StatusCode>(c);
        }
      }
      return absl::Status(mapped, absl::StrCat("--rpc ", BenchRpcName(o.rpc), ": probe call (",
                                               BenchRpcName(probe.rpc), ") failed: ", probe.code,
                                               ": ", probe.message));
    }
  }
  return absl::OkStatus();
}

// The threads' tallies as one result. The window runs from the first recorded call's start to
// the last one's end: a warm-up call that overlaps measure_start would otherwise count as idle
// measured time.
LoadResult Merge(const LoadOptions& o, const std::vector<ThreadTally>& tallies,
                 Clock::time_point measure_start) {
  LoadResult result;
  result.rpc = o.rpc;
  result.clients = o.clients;
  result.channels = o.channels;
  Clock::time_point first_start = Clock::time_point::max();
  Clock::time_point last_end = measure_start;
  Clock::time_point first_error_time = Clock::time_point::max();
  for (const ThreadTally& tally : tallies) {
    result.latency.Merge(tally.latency);
    result.ok_calls += tally.ok_calls;
    result.errors += tally.errors;
    result.samples += tally.samples;
    for (const auto& [code, count] : tally.errors_by_code) result.errors_by_code[code] += count;
    for (const auto& [rpc, part] : tally.by_rpc) result.by_rpc[rpc].Merge(part);
    result.late_calls += tally.late_calls;
    if (!tally.first_error.empty() && tally.first_error_time < first_error_time) {
      first_error_time = tally.first_error_time;
      result.first_error = tally.first_error;
    }
    first_start = std::min(first_start, tally.first_start);
    last_end = std::max(last_end, tally.last_end);
  }
  if (first_start < last_end) {
    result.elapsed_seconds = std::chrono::duration<double>(last_end - first_start).count();
  }
  return result;
}

}  // namespace

absl::StatusOr<LoadResult> LoadGenerator::Run() {
  const LoadOptions& o = options_;
  if (absl::Status valid = o.Validate(); !valid.ok()) return valid;
  absl::StatusOr<std::unique_ptr<Connection>> connected = Connection::Connect(o.client);
  if (!connected.ok()) return connected.status();
  const Connection& connection = **connected;
  if (absl::Status reachable = CheckReachable(connection); !reachable.ok()) return reachable;

  fmpc::v1::ModelSpec spec;
  if (o.rpc == BenchRpc::kPredict || o.rpc == BenchRpc::kOptimize || o.rpc == BenchRpc::kMix) {
    absl::StatusOr<fmpc::v1::ModelSpec> fetched = FetchModel(connection, o.model);
    if (!fetched.ok()) return fetched.status();
    spec = *std::move(fetched);
  }
  absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials =
      Credentials(connection.options());
  if (!credentials.ok()) return credentials.status();

  const std::int64_t base_us = absl::ToUnixMicros(absl::Now());
  std::vector<std::shared_ptr<grpc::Channel>> channels;
  for (int t = 0; t < o.clients; ++t) {
    channels.push_back(o.channels == ChannelMode::kShared
                           ? connection.channel()
                           : OwnChannel(connection.options(), *credentials));
  }
  // Every connection is up before the first measured call, one after the other: the run
  // measures calls, not a burst of 64 simultaneous connects (which once failed 1,092 calls
  // with UNAVAILABLE "failed to connect to all addresses" on a loaded machine).
  // (A generous connect deadline: a run with 1 ms call deadlines still gets its connections.)
  if (absl::Status up =
          ConnectAll(channels, std::max(o.call_timeout, std::chrono::milliseconds(10000)));
      !up.ok()) {
    return up;
  }
  std::vector<std::unique_ptr<CallMaker>> makers = MakeCallers(o, spec, channels, base_us);
  if (absl::Status probed = Probe(o, spec, connection, *makers[0], base_us); !probed.ok()) {
    return probed;
  }

  std::vector<ThreadTally> tallies(static_cast<std::size_t>(o.clients));
  const Clock::time_point start = Clock::now();
  const Clock::time_point measure_start = start + Seconds(o.warmup_seconds);
  const Clock::time_point measure_end = measure_start + Seconds(o.seconds);
  {
    std::vector<std::jthread> threads;
    threads.reserve(static_cast<std::size_t>(o.clients));
    for (std::size_t t = 0; t < tallies.size(); ++t) {
      threads.emplace_back([&, t] {
        RunThread(*makers[t], connection, o.call_timeout, o.rpc == BenchRpc::kMix, measure_start,
                  measure_end, tallies[t]);
      });
    }
  }  // jthreads join here

  return Merge(o, tallies, measure_start);
}

}  // namespace fmpc
