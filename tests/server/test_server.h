// A real fmpc-server in the test process: a fresh SQLite file in a temp dir, listening on a
// kernel-chosen loopback port, and a client Connection to it. No mocks of gRPC or SQLite.
#ifndef FMPC_TESTS_SERVER_TEST_SERVER_H_
#define FMPC_TESTS_SERVER_TEST_SERVER_H_

#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include <memory>
#include <string>
#include <vector>

#include "client/connection.h"
#include "client/raw_call.h"
#include "server/config.h"
#include "server/server.h"
#include "testing/temp_dir.h"

namespace fmpc::testing {

inline constexpr char kHistorianToken[] = "historian-token-0123456789";
inline constexpr char kOperatorToken[] = "operator-token-0123456789";
inline constexpr char kAdminToken[] = "admin-token-0123456789abcd";

inline ServerConfig TestConfig(const std::string& dir, bool with_tokens) {
  ServerConfig config;
  config.listen = "127.0.0.1:0";
  config.db_path = dir + "/fmpc.db";
  config.log_level = "warn";
  if (with_tokens) {
    config.tokens = {{"dcs", kHistorianToken, Role::kHistorian},
                     {"console", kOperatorToken, Role::kOperator},
                     {"root", kAdminToken, Role::kAdmin}};
  }
  return config;
}

class TestServer {
 public:
  explicit TestServer(ServerConfig config) : config_(std::move(config)) {
    spdlog::set_level(spdlog::level::warn);
    absl::StatusOr<std::unique_ptr<FmpcServer>> server = FmpcServer::Start(config_);
    EXPECT_TRUE(server.ok()) << server.status();
    if (server.ok()) server_ = *std::move(server);
  }

  // A connection with `token` (empty = none).
  std::unique_ptr<Connection> Connect(const std::string& token) const {
    ClientOptions options;
    options.server = "127.0.0.1:" + std::to_string(server_->port());
    options.token = token;
    absl::StatusOr<std::unique_ptr<Connection>> c = Connection::Connect(options);
    EXPECT_TRUE(c.ok()) << c.status();
    return c.ok() ? *std::move(c) : nullptr;
  }

  FmpcServer* server() { return server_.get(); }
  const ServerConfig& config() const { return config_; }
  void Stop() { server_.reset(); }

 private:
  ServerConfig config_;
  std::unique_ptr<FmpcServer> server_;
};

// Sends `batches` on one Ingest stream and returns the answer (or the call's status).
inline absl::StatusOr<fmpc::v1::IngestResponse> IngestBatches(
    const Connection& c, const std::vector<fmpc::v1::IngestBatch>& batches) {
  auto context = c.NewContext();
  fmpc::v1::IngestResponse response;
  auto writer = c.historian().Ingest(context.get(), &response);
  for (const auto& b : batches) {
    if (!writer->Write(b)) break;
  }
  writer->WritesDone();
  grpc::Status status = writer->Finish();
  if (!status.ok()) return FromGrpcStatus(status);
  return response;
}

// Raw bytes as the messages of one Ingest stream (each entry one message), then half-close
// (client/raw_call.h). On OK, `response` holds the parsed IngestResponse.
inline grpc::Status RawIngest(const Connection& c, const std::vector<std::string>& messages,
                              fmpc::v1::IngestResponse* response) {
  std::string answer;
  grpc::Status status = RawClientStream(c, "/fmpc.v1.Historian/Ingest", messages, &answer);
  if (status.ok()) {
    EXPECT_TRUE(response->ParseFromString(answer));
  }
  return status;
}

// A SISO first-order plant y_{k+1} = a y_k + b u_k sampled every second, driven by a
// deterministic pseudo-random binary input: tags "y" (range [0, 10]) and "u" (range [0, 1]).
inline std::vector<fmpc::v1::IngestBatch> FirstOrderPlantData(int samples, int64_t t0_us = 0) {
  fmpc::v1::IngestBatch batch;
  double y = 2.0;
  uint32_t state = 12345u;
  double u = 0.5;
  for (int k = 0; k < samples; ++k) {
    if (k % 5 == 0) {
      state = state * 1103515245u + 12345u;
      u = 0.2 + 0.6 * static_cast<double>((state >> 16) & 0xff) / 255.0;
    }
    for (const auto& [tag, value] : {std::pair<const char*, double>{"y", y}, {"u", u}}) {
      fmpc::v1::Sample* s = batch.add_samples();
      s->set_tag(tag);
      s->set_timestamp_us(t0_us + int64_t{k} * 1000000);
      s->set_value(value);
    }
    y = 0.9 * y + 0.8 * u;
  }
  return {batch};
}

// The model of FirstOrderPlantData: n = m = 1, Ts = 1 s.
inline fmpc::v1::ModelSpec FirstOrderModel(const std::string& name) {
  fmpc::v1::ModelSpec spec;
  spec.set_name(name);
  auto* y = spec.add_outputs();
  y->set_tag("y");
  y->set_range_lo(0.0);
  y->set_range_hi(10.0);
  auto* u = spec.add_inputs();
  u->set_tag("u");
  u->set_range_lo(0.0);
  u->set_range_hi(1.0);
  spec.set_sample_period_s(1.0);
  spec.set_output_order(1);
  spec.set_input_order(1);
  return spec;
}

inline grpc::Status CreateModel(const Connection& c, const fmpc::v1::ModelSpec& spec) {
  fmpc::v1::CreateModelRequest request;
  *request.mutable_spec() = spec;
  fmpc::v1::Model response;
  auto context = c.NewContext();
  return c.models().CreateModel(context.get(), request, &response);
}

// The status of one unary call, its answer dropped (for the tests of refusals).
template <typename Stub, typename Request, typename Response>
grpc::Status StatusOf(const Connection& c, Stub& stub,
                      grpc::Status (Stub::*method)(grpc::ClientContext*, const Request&, Response*),
                      const Request& request) {
  Response ignored;
  return CallUnary(c, stub, method, request, &ignored);
}

// True when the server's health service answers SERVING.
inline bool IsServing(const Connection& c) {
  grpc::health::v1::HealthCheckResponse health;
  const grpc::Status s = CallUnary(c, c.health(), &grpc::health::v1::Health::Stub::Check,
                                   grpc::health::v1::HealthCheckRequest(), &health);
  return s.ok() && health.status() == grpc::health::v1::HealthCheckResponse::SERVING;
}

// Runs RebuildRuleSet to the end; the stream's status, and the final statistics in `done`
// (may be null).
inline grpc::Status RebuildStream(const Connection& c,
                                  const fmpc::v1::RebuildRuleSetRequest& request,
                                  fmpc::v1::BuildStatistics* done = nullptr) {
  auto context = c.NewContext();
  auto reader = c.models().RebuildRuleSet(context.get(), request);
  fmpc::v1::RebuildEvent event;
  while (reader->Read(&event)) {
    if (event.has_done() && done != nullptr) *done = event.done();
  }
  return reader->Finish();
}

// Runs RebuildRuleSet to the end; returns the final statistics.
inline absl::StatusOr<fmpc::v1::BuildStatistics> RebuildWith(
    const Connection& c, const fmpc::v1::RebuildRuleSetRequest& request) {
  fmpc::v1::BuildStatistics done;
  grpc::Status status = RebuildStream(c, request, &done);
  if (!status.ok()) return FromGrpcStatus(status);
  return done;
}

// Predict of `model` over `horizon` steps with one planned input `tag` held at `value`.
inline fmpc::v1::PredictRequest PredictRequestOf(const std::string& model, int horizon,
                                                 const std::string& tag, double value) {
  fmpc::v1::PredictRequest r;
  r.set_model(model);
  r.set_horizon(horizon);
  fmpc::v1::TagValues* u = r.add_planned_inputs();
  u->set_tag(tag);
  u->add_values(value);
  return r;
}

// OptimizeMove of `model` to one set point `tag` = `value`.
inline fmpc::v1::OptimizeMoveRequest MoveRequestOf(const std::string& model, const std::string& tag,
                                                   double value) {
  fmpc::v1::OptimizeMoveRequest r;
  r.set_model(model);
  fmpc::v1::TagValue* sp = r.add_set_points();
  sp->set_tag(tag);
  sp->set_value(value);
  return r;
}

// A rebuild that always activates its version: the suites that use it test serving, and their
// linear test plant is one the ARX baseline fits exactly, so the validation gate refuses the
// predictor variants that only approximate it (RAW, AVERAGE; the gate is tested in
// validation_test.cc).
inline absl::StatusOr<fmpc::v1::BuildStatistics> Rebuild(const Connection& c,
                                                         const std::string& model) {
  fmpc::v1::RebuildRuleSetRequest request;
  request.set_model(model);
  request.set_force_activation(true);
  return RebuildWith(c, request);
}

// A server with tokens, admin, operator and historian connections, and `samples` of
// FirstOrderPlantData in its historian (StartWithHistory, from a derived fixture's SetUp);
// StartWithModel adds the model "plant" with an active rule set built from them.
class FirstOrderPlantServer : public ::testing::Test {
 protected:
  // TestConfig with tokens in this fixture's directory, for a fixture to adjust.
  ServerConfig Config() const { return TestConfig(dir_.path(), /*with_tokens=*/true); }

  void StartWithHistory(int samples, const ServerConfig& config) {
    server_ = std::make_unique<TestServer>(config);
    admin_ = server_->Connect(kAdminToken);
    op_ = server_->Connect(kOperatorToken);
    hist_ = server_->Connect(kHistorianToken);
    absl::StatusOr<fmpc::v1::IngestResponse> ingested =
        IngestBatches(*hist_, FirstOrderPlantData(samples));
    ASSERT_TRUE(ingested.ok()) << ingested.status();
    history_accepted_ = ingested->accepted();
  }
  void StartWithHistory(int samples) { StartWithHistory(samples, Config()); }

  void StartWithModel(int samples, const ServerConfig& config) {
    ASSERT_NO_FATAL_FAILURE(StartWithHistory(samples, config));
    ASSERT_TRUE(CreateModel(*admin_, FirstOrderModel("plant")).ok());
    absl::StatusOr<fmpc::v1::BuildStatistics> built = Rebuild(*admin_, "plant");
    ASSERT_TRUE(built.ok()) << built.status();
  }

  TempDir dir_;
  std::unique_ptr<TestServer> server_;
  std::unique_ptr<Connection> admin_, op_, hist_;
  int64_t history_accepted_ = 0;  // Samples of the history the historian accepted.
};

}  // namespace fmpc::testing

#endif  // FMPC_TESTS_SERVER_TEST_SERVER_H_
