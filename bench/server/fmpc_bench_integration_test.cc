// Runs the real fmpc-server (one process for the suite, loopback port 0, temporary SQLite file)
// and the real fmpc-bench binary against it, parsing the --json line with protobuf's JSON parser.
#include <fcntl.h>
#include <gmock/gmock.h>
#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>

#include "bench/server/bench_run.h"
#include "fmpc/v1/control.grpc.pb.h"
#include "fmpc/v1/historian.grpc.pb.h"

namespace fmpc {
namespace {

using ::fmpc::testing::BenchRun;
using ::fmpc::testing::Number;
using ::fmpc::testing::ParseJsonLine;
using ::testing::HasSubstr;

std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class BenchAgainstServer : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    char dir_template[] = "/tmp/fmpc_bench_it_XXXXXX";
    ASSERT_NE(mkdtemp(dir_template), nullptr);
    dir_ = new std::filesystem::path(dir_template);
    const std::string db = (*dir_ / "bench.db").string();
    const std::string log = (*dir_ / "server.log").string();
    pid_ = fork();
    ASSERT_GE(pid_, 0);
    if (pid_ == 0) {
      const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
      dup2(fd, STDERR_FILENO);
      dup2(fd, STDOUT_FILENO);
      execl(FMPC_SERVER_BINARY, FMPC_SERVER_BINARY, "--db", db.c_str(), "--listen", "127.0.0.1:0",
            "--log-level", "info", static_cast<char*>(nullptr));
      _exit(127);
    }
    // The server logs "event=serving port=N" once health is SERVING.
    const std::regex serving("event=serving port=([0-9]+)");
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (std::chrono::steady_clock::now() < give_up) {
      std::smatch m;
      const std::string text = ReadFile(log);
      if (std::regex_search(text, m, serving)) {
        port_ = std::stoi(m[1].str());
        break;
      }
      int status = 0;
      ASSERT_EQ(waitpid(pid_, &status, WNOHANG), 0) << "fmpc-server exited:\n" << text;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    ASSERT_GT(port_, 0) << "fmpc-server did not report serving:\n" << ReadFile(log);
    // Keep the bench from picking up a developer's token or CA from the environment.
    unsetenv("FMPC_TOKEN");
    unsetenv("FMPC_CA_CERT");
    unsetenv("FMPC_SERVER");
  }

  static void TearDownTestSuite() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      int status = 0;
      for (int i = 0; i < 200 && waitpid(pid_, &status, WNOHANG) == 0; ++i) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
      if (waitpid(pid_, &status, WNOHANG) == 0) {
        kill(pid_, SIGKILL);
        waitpid(pid_, &status, 0);
      }
    }
    if (dir_ != nullptr) {
      std::filesystem::remove_all(*dir_);
      delete dir_;
    }
  }

  static std::string Address() { return "127.0.0.1:" + std::to_string(port_); }

  // Runs fmpc-bench with `args`; stdout captured, stderr to a file.
  static BenchRun Bench(const std::string& args) {
    return testing::RunBench(args, (*dir_ / "bench.err").string());
  }

  // fmpc-bench against the server with `args` exits `code`, saying `message` on stderr.
  static void ExpectBenchFails(const std::string& args, int code, const std::string& message) {
    SCOPED_TRACE("fmpc-bench " + args);
    const BenchRun r = Bench("--server " + Address() + " " + args);
    EXPECT_EQ(r.exit_code, code);
    EXPECT_THAT(r.err, HasSubstr(message));
  }

  static inline std::filesystem::path* dir_ = nullptr;
  static inline pid_t pid_ = -1;
  static inline int port_ = 0;
};

TEST_F(BenchAgainstServer, HealthJsonParsesWithoutErrors) {
  const BenchRun r =
      Bench("--server " + Address() + " --rpc health --clients 2 --seconds 1 --warmup 0.2 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const google::protobuf::Struct json = ParseJsonLine(r.out);
  EXPECT_EQ(json.fields().at("rpc").string_value(), "health");
  EXPECT_EQ(Number(json, "clients"), 2.0);
  EXPECT_EQ(Number(json, "errors"), 0.0);
  EXPECT_GT(Number(json, "rps"), 0.0);
  EXPECT_GT(Number(json, "p50_us"), 0.0);
  EXPECT_LE(Number(json, "p50_us"), Number(json, "p90_us"));
  EXPECT_LE(Number(json, "p90_us"), Number(json, "p99_us"));
}

TEST_F(BenchAgainstServer, IngestStoresEverySampleOnTheBenchTags) {
  const BenchRun r = Bench("--server " + Address() +
                           " --rpc ingest --clients 2 --seconds 1 --warmup 0.2 --batch 2000 "
                           "--json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const google::protobuf::Struct json = ParseJsonLine(r.out);
  EXPECT_EQ(json.fields().at("rpc").string_value(), "ingest");
  EXPECT_EQ(Number(json, "errors"), 0.0);
  EXPECT_GT(Number(json, "samples_per_s"), 0.0);
  // Every acknowledged sample is a whole batch of the measured window.
  EXPECT_EQ(Number(json, "samples"), 2000.0 * Number(json, "calls"));

  auto stub = fmpc::v1::Historian::NewStub(
      grpc::CreateChannel(Address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  fmpc::v1::ListTagsRequest request;
  request.set_prefix("fmpc_bench.ingest.");
  fmpc::v1::ListTagsResponse response;
  ASSERT_TRUE(stub->ListTags(&context, request, &response).ok());
  EXPECT_EQ(response.tags_size(), 4);  // the default --ingest-tags
}

TEST_F(BenchAgainstServer, UnknownModelFailsWithClearMessage) {
  ExpectBenchFails("--rpc predict --model no_such_model --clients 1 --seconds 1", 1,
                   "no model 'no_such_model'");
}

TEST_F(BenchAgainstServer, MissingModelFlagIsUsageError) {
  ExpectBenchFails("--rpc optimize --clients 1 --seconds 1", 2, "--model: required");
}

// Three loops, each on its own model (prepared by the bench), one Ingest and one OptimizeMove
// per 500 ms period: every sample due in the window is answered in time, and the server holds
// each loop's samples and moves.
TEST_F(BenchAgainstServer, LoopsRunEveryLoopOnItsOwnModel) {
  const BenchRun r = Bench("--server " + Address() +
                           " --rpc loops --models 3 --period-ms 500 --seconds 2 --warmup 0.5");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const google::protobuf::Struct json = ParseJsonLine(r.out);
  EXPECT_EQ(json.fields().at("rpc").string_value(), "loops");
  EXPECT_EQ(Number(json, "models"), 3.0);
  EXPECT_EQ(Number(json, "samples"), 12.0);  // 2 s / 500 ms per loop
  EXPECT_EQ(Number(json, "missed"), 0.0);
  EXPECT_GT(Number(json, "move_p50_us"), 0.0);
  EXPECT_LE(Number(json, "move_p50_us"), Number(json, "move_p99_us"));

  auto channel = grpc::CreateChannel(Address(), grpc::InsecureChannelCredentials());
  auto control = fmpc::v1::Control::NewStub(channel);
  auto historian = fmpc::v1::Historian::NewStub(channel);
  for (int i = 0; i < 3; ++i) {
    const std::string model = "fmpc_bench.loop." + std::to_string(i);
    grpc::ClientContext moves_context;
    fmpc::v1::ListMovesRequest moves_request;
    moves_request.set_model(model);
    fmpc::v1::ListMovesResponse moves;
    ASSERT_TRUE(control->ListMoves(&moves_context, moves_request, &moves).ok()) << model;
    EXPECT_GE(moves.moves_size(), 4) << model;  // window and warm-up
    grpc::ClientContext query_context;
    fmpc::v1::QueryRequest query;
    query.add_tags(model + ".y");
    query.set_order(fmpc::v1::QUERY_ORDER_DESCENDING);
    query.set_limit(1);
    fmpc::v1::QueryResponse latest;
    ASSERT_TRUE(historian->Query(&query_context, query, &latest).ok()) << model;
    ASSERT_EQ(latest.series_size(), 1);
    ASSERT_EQ(latest.series(0).points_size(), 1);
    // The loop's samples are stamped from the run's wall clock on, after the bench's history.
    EXPECT_GT(latest.series(0).points(0).timestamp_us(), 2000 * 1'000'000LL) << model;
  }
}

TEST_F(BenchAgainstServer, LoopsNeedAtLeastOneModel) {
  ExpectBenchFails("--rpc loops --models 0 --period-ms 500 --seconds 1", 2,
                   "--models: must be in [1, 2000], got 0");
}

TEST(BenchWithoutServer, UnreachableServerFailsWithClearMessage) {
  // A port that was free a moment ago: bind to 0, read it, close.
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  socklen_t len = sizeof(addr);
  ASSERT_EQ(getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len), 0);
  const int port = ntohs(addr.sin_port);
  close(fd);
  const std::string command = std::string(FMPC_BENCH_BINARY) +
                              " --server 127.0.0.1:" + std::to_string(port) +
                              " --rpc health --clients 1 --seconds 1 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string out;
  std::array<char, 4096> buffer{};
  while (fgets(buffer.data(), static_cast<int>(buffer.size()), pipe) != nullptr)
    out += buffer.data();
  const int status = pclose(pipe);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1);
  EXPECT_THAT(out, HasSubstr("cannot reach fmpc-server"));
}

}  // namespace
}  // namespace fmpc
