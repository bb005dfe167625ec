// The short version of deploy/load.sh: the real fmpc-server (a child process, a temp SQLite
// file, a model "plant" with an active rule set) and the real fmpc-bench.
//   - mixed load (Ingest + Predict + OptimizeMove, 8 clients, 3 s): no error at all, every RPC
//     ran, every call within its deadline, p99 reported;
//   - overload (queues of one job, 16 clients): the only error is RESOURCE_EXHAUSTED, calls still
//     succeed, nothing outlives its deadline (no hang), the server is healthy afterwards;
//   - a deadline shorter than any solve: DEADLINE_EXCEEDED, and the server keeps serving.
#include <gmock/gmock.h>
#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

#include "bench/server/bench_run.h"
#include "tests/server/child_server.h"
#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::fmpc::testing::ChildServer;
using ::fmpc::testing::TempDir;

class LoadMix : public ::testing::Test {
 protected:
  // A server whose queues are `queue` jobs deep (0 = defaults) with the model built.
  void StartServer(int queue) {
    const std::string config = dir_.path() + "/fmpc-" + std::to_string(queue) + ".toml";
    std::FILE* f = std::fopen(config.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fprintf(f, "db = \"%s/fmpc.db\"\nlisten = \"127.0.0.1:0\"\nlog_level = \"warn\"\n",
                 dir_.path().c_str());
    if (queue > 0) std::fprintf(f, "[queues]\nsolves = %d\nstorage = %d\n", queue, queue);
    std::fclose(f);
    server_ = std::make_unique<ChildServer>(std::vector<std::string>{"--config", config},
                                            dir_.path() + "/server.log");
    ASSERT_TRUE(server_->Start()) << server_->log();
    connection_ = testing::ConnectTo(*server_);
    ASSERT_NE(connection_, nullptr);
    if (!built_) {
      ASSERT_TRUE(testing::IngestBatches(*connection_, testing::FirstOrderPlantData(2000)).ok());
      ASSERT_TRUE(testing::CreateModel(*connection_, testing::FirstOrderModel("plant")).ok());
      ASSERT_TRUE(testing::Rebuild(*connection_, "plant").ok());
      built_ = true;
    }
  }

  // fmpc-bench against the server with `args`.
  testing::BenchRun Bench(const std::string& args) const {
    return testing::RunBench("--server " + server_->address() + " " + args);
  }

  void StopServer() {
    server_->Signal(SIGTERM);
    const int status = server_->Wait(std::chrono::seconds(30));
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
        << testing::DescribeWaitStatus(status);
  }

  TempDir dir_;
  std::unique_ptr<ChildServer> server_;
  std::unique_ptr<Connection> connection_;
  bool built_ = false;
};

TEST_F(LoadMix, MixedLoadHasNoErrorsAndEveryCallMeetsItsDeadline) {
  StartServer(0);
  const testing::BenchRun r = Bench(
      "--rpc mix --model plant --clients 8 --seconds 3 --warmup 0.5 --batch 100 --timeout-ms 5000"
      " --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const google::protobuf::Struct json = testing::ParseJsonLine(r.out);
  EXPECT_EQ(json.fields().at("rpc").string_value(), "mix");
  EXPECT_EQ(testing::Number(json, "errors"), 0);
  EXPECT_EQ(testing::Number(json, "late_calls"), 0);
  EXPECT_GT(testing::Number(json, "p99_us"), 0);
  EXPECT_GT(testing::Number(json, "samples"), 0);
  const auto& by_rpc = json.fields().at("by_rpc").struct_value().fields();
  for (const char* rpc : {"ingest", "predict", "optimize"}) {
    ASSERT_EQ(by_rpc.count(rpc), 1u) << r.out;
    EXPECT_GT(testing::Number(by_rpc.at(rpc).struct_value(), "calls"), 0) << rpc;
    EXPECT_EQ(testing::Number(by_rpc.at(rpc).struct_value(), "errors"), 0) << rpc;
  }
  StopServer();
}

TEST_F(LoadMix, OverloadAnswersResourceExhaustedAndNeverHangs) {
  StartServer(1);
  const testing::BenchRun r = Bench(
      "--rpc mix --mix 0:1:1 --model plant --clients 16 --seconds 2 --warmup 0 --timeout-ms 5000"
      " --json");
  EXPECT_EQ(r.exit_code, 1) << "some calls must be refused: " << r.out;
  const google::protobuf::Struct json = testing::ParseJsonLine(r.out);
  const auto& codes = json.fields().at("errors_by_code").struct_value().fields();
  EXPECT_GT(codes.size(), 0u) << r.out;
  for (const auto& [code, count] : codes) {
    EXPECT_EQ(code, "RESOURCE_EXHAUSTED") << count.number_value() << " calls: " << r.out;
  }
  EXPECT_GT(testing::Number(json, "calls"), 0) << "the server must keep serving some calls";
  EXPECT_EQ(testing::Number(json, "late_calls"), 0);
  EXPECT_THAT(json.fields().at("first_error").string_value(),
              ::testing::StartsWith("RESOURCE_EXHAUSTED: "));
  EXPECT_TRUE(testing::IsServing(*connection_));
  StopServer();
}

TEST_F(LoadMix, ExpiredDeadlineIsDeadlineExceededAndTheServerKeepsServing) {
  StartServer(0);
  fmpc::v1::OptimizeMoveRequest move = testing::MoveRequestOf("plant", "y", 5.0);
  // Deadlines from 1 ms down to below the loopback round trip: a fast machine may answer a move
  // within 1 ms, none answers within 30 µs, so some calls must expire wherever they are.
  const int deadlines_us[] = {1000, 300, 100, 30};
  int expired = 0;
  for (int i = 0; i < 20; ++i) {
    fmpc::v1::OptimizeMoveResponse response;
    auto context = connection_->NewContext();
    context->set_deadline(std::chrono::system_clock::now() +
                          std::chrono::microseconds(deadlines_us[i % 4]));
    const auto start = std::chrono::steady_clock::now();
    const grpc::Status s = connection_->control().OptimizeMove(context.get(), move, &response);
    EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(1));
    EXPECT_TRUE(s.ok() || s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED)
        << s.error_code() << ": " << s.error_message();
    expired += s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED ? 1 : 0;
  }
  EXPECT_GT(expired, 0);
  fmpc::v1::OptimizeMoveResponse response;
  auto context = connection_->NewContext(std::chrono::milliseconds(10000));
  const grpc::Status s = connection_->control().OptimizeMove(context.get(), move, &response);
  EXPECT_TRUE(s.ok()) << s.error_message();
  StopServer();
}

}  // namespace
}  // namespace fmpc
