// The gRPC layer: raw bytes as request messages to a running server. One real fmpc-server runs
// in the process (loopback, its own SQLite file in a temporary folder, the models of
// fuzz_model_specs.h 0 and 1 built from a simulated history and active). Each input is one call:
// byte 0 picks the method, the rest is the message as it goes on the wire; for Ingest, byte 1
// also says into how many messages (1–4) the rest is cut. Must hold for every input: the server
// answers with a status that is not UNKNOWN and whose message is at most 4 KiB, and it stays
// SERVING (checked every 64 inputs). Methods that only delete or roll back are left out: they
// would take away the models that let the other calls reach the controller.
#include <spdlog/spdlog.h>
#include <stdlib.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "client/connection.h"
#include "client/raw_call.h"
#include "fmpc/v1/historian.pb.h"
#include "fmpc/v1/models.pb.h"
#include "fuzz/fuzz_model_specs.h"
#include "server/config.h"
#include "server/server.h"

namespace {

void Check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "grpc_request fuzzer: %s\n", what);
    std::abort();
  }
}

constexpr const char* kUnaryMethods[] = {
    "/fmpc.v1.Control/Predict",        "/fmpc.v1.Control/OptimizeMove",
    "/fmpc.v1.Historian/Query",        "/fmpc.v1.Historian/ListTags",
    "/fmpc.v1.Models/CreateModel",     "/fmpc.v1.Models/GetModel",
    "/fmpc.v1.Models/ListModels",      "/fmpc.v1.Models/ListRuleSets",
    "/fmpc.v1.Models/ActivateRuleSet", "/grpc.health.v1.Health/Check",
    "/fmpc.v1.Control/ListMoves",      "/fmpc.v1.Control/ResetController",
};
constexpr int kUnaryCount = sizeof(kUnaryMethods) / sizeof(kUnaryMethods[0]);

// A deterministic random-step history of every tag of `spec`: inputs hold a level for 5–20 s,
// outputs follow the sum of the inputs through a first-order lag, within their ranges.
fmpc::v1::IngestBatch History(const fmpc::v1::ModelSpec& spec, int samples) {
  fmpc::v1::IngestBatch batch;
  uint32_t state = 2463534242u;
  auto next = [&state] {
    state ^= state << 13;
    state ^= state >> 17;
    state ^= state << 5;
    return static_cast<double>(state % 10000) / 10000.0;
  };
  std::vector<double> level(static_cast<size_t>(spec.inputs_size() + spec.disturbances_size()));
  std::vector<double> y(static_cast<size_t>(spec.outputs_size()), 0.5);
  auto add = [&batch](const fmpc::v1::TagSpec& tag, int k, double scaled) {
    fmpc::v1::Sample* s = batch.add_samples();
    s->set_tag(tag.tag());
    s->set_timestamp_us(int64_t{k} * 1'000'000);
    s->set_value(tag.range_lo() + scaled * (tag.range_hi() - tag.range_lo()));
  };
  for (int k = 0; k < samples; ++k) {
    double drive = 0.0;
    for (size_t j = 0; j < level.size(); ++j) {
      if (k % (5 + static_cast<int>(j) * 7) == 0) level[j] = 0.1 + 0.8 * next();
      drive += level[j] / static_cast<double>(level.size());
    }
    for (int i = 0; i < spec.outputs_size(); ++i) {
      y[static_cast<size_t>(i)] += 0.1 * (drive - y[static_cast<size_t>(i)]);
      add(spec.outputs(i), k, y[static_cast<size_t>(i)]);
    }
    for (int j = 0; j < spec.inputs_size(); ++j)
      add(spec.inputs(j), k, level[static_cast<size_t>(j)]);
    for (int j = 0; j < spec.disturbances_size(); ++j) {
      add(spec.disturbances(j), k, level[static_cast<size_t>(spec.inputs_size() + j)]);
    }
  }
  return batch;
}

class Fixture {
 public:
  Fixture() {
    spdlog::set_level(spdlog::level::off);
    std::string dir = (std::filesystem::temp_directory_path() / "fmpc-fuzz-XXXXXX").string();
    Check(mkdtemp(dir.data()) != nullptr, "mkdtemp");
    fmpc::ServerConfig config;
    config.listen = "127.0.0.1:0";
    config.db_path = dir + "/fmpc.db";
    config.log_level = "error";
    absl::StatusOr<std::unique_ptr<fmpc::FmpcServer>> server = fmpc::FmpcServer::Start(config);
    Check(server.ok(), "the server does not start");
    server_ = *std::move(server);
    fmpc::ClientOptions options;
    options.server = "127.0.0.1:" + std::to_string(server_->port());
    options.default_timeout = std::chrono::milliseconds(10000);
    absl::StatusOr<std::unique_ptr<fmpc::Connection>> c = fmpc::Connection::Connect(options);
    Check(c.ok(), "no connection");
    connection_ = *std::move(c);
    for (int i = 0; i < 2; ++i) AddModel(fmpc::fuzz::SpecFor(i));
  }

  const fmpc::Connection& connection() const { return *connection_; }

 private:
  void AddModel(const fmpc::v1::ModelSpec& spec) {
    {
      auto context = connection_->NewContext();
      fmpc::v1::IngestResponse response;
      auto writer = connection_->historian().Ingest(context.get(), &response);
      writer->Write(History(spec, 3000));
      writer->WritesDone();
      Check(writer->Finish().ok(), "history not ingested");
    }
    {
      fmpc::v1::CreateModelRequest request;
      *request.mutable_spec() = spec;
      fmpc::v1::Model model;
      auto context = connection_->NewContext();
      Check(connection_->models().CreateModel(context.get(), request, &model).ok(),
            "model not created");
    }
    fmpc::v1::RebuildRuleSetRequest request;
    request.set_model(spec.name());
    request.set_force_activation(true);
    auto context = connection_->NewContext(std::chrono::milliseconds(120000));
    auto reader = connection_->models().RebuildRuleSet(context.get(), request);
    fmpc::v1::RebuildEvent event;
    while (reader->Read(&event)) {
    }
    Check(reader->Finish().ok(), "rule set not built");
  }

  std::unique_ptr<fmpc::FmpcServer> server_;
  std::unique_ptr<fmpc::Connection> connection_;
};

const Fixture& TheFixture() {
  static const Fixture* fixture = new Fixture;  // lives until the process ends
  return *fixture;
}

grpc::Status Unary(const fmpc::Connection& c, const char* method, const uint8_t* data,
                   size_t size) {
  return fmpc::RawUnaryCall(c, method, std::string(reinterpret_cast<const char*>(data), size));
}

grpc::Status Ingest(const fmpc::Connection& c, const uint8_t* data, size_t size) {
  if (size < 1) return grpc::Status::OK;
  const size_t parts = 1 + data[0] % 4;
  const std::string bytes(reinterpret_cast<const char*>(data + 1), size - 1);
  const size_t step = bytes.size() / parts;
  std::vector<std::string> messages;
  for (size_t p = 0; p < parts; ++p) {
    messages.push_back(bytes.substr(p * step, p + 1 == parts ? std::string::npos : step));
  }
  std::string answer;
  return fmpc::RawClientStream(c, "/fmpc.v1.Historian/Ingest", messages, &answer);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static int64_t calls = 0;
  const Fixture& fixture = TheFixture();
  if (size < 1) return 0;
  const int method = data[0] % (kUnaryCount + 1);
  const grpc::Status status =
      method == kUnaryCount
          ? Ingest(fixture.connection(), data + 1, size - 1)
          : Unary(fixture.connection(), kUnaryMethods[method], data + 1, size - 1);
  Check(status.error_code() != grpc::StatusCode::UNKNOWN, "a call answered UNKNOWN");
  Check(status.error_message().size() <= 4096, "a status message longer than 4 KiB");
  if (++calls % 64 == 0) {
    grpc::health::v1::HealthCheckResponse health;
    auto context = fixture.connection().NewContext();
    Check(fixture.connection().health().Check(context.get(), {}, &health).ok(),
          "health check failed");
    Check(health.status() == grpc::health::v1::HealthCheckResponse::SERVING, "not SERVING");
  }
  return 0;
}
