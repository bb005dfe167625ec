// GET /metrics on the HTTP port of a real server: the Prometheus text format parses line by
// line, and the counters count what the test did.
#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <map>
#include <memory>
#include <regex>
#include <sstream>
#include <string>

#include "tests/server/test_server.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

// One HTTP/1.1 request on loopback; the whole answer (status line, headers, body).
std::string Http(int port, const std::string& method, const std::string& path) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
    ::close(fd);
    return "";
  }
  const std::string request =
      method + " " + path + " HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n";
  (void)!::write(fd, request.data(), request.size());
  std::string answer;
  char buffer[4096];
  for (ssize_t n; (n = ::read(fd, buffer, sizeof(buffer))) > 0;) {
    answer.append(buffer, static_cast<size_t>(n));
  }
  ::close(fd);
  return answer;
}

// "name{labels}" → value, for every sample line; fails the test on a line that is neither a
// sample nor a HELP/TYPE comment, or a sample of a metric without a TYPE line before it.
std::map<std::string, double> ParseExposition(const std::string& body) {
  static const std::regex kSample(
      R"(([a-zA-Z_:][a-zA-Z0-9_:]*)(\{([a-zA-Z_][a-zA-Z0-9_]*="([^"\\]|\\.)*",?)*\})? (\S+))");
  static const std::regex kComment(R"(# (HELP|TYPE) ([a-zA-Z_:][a-zA-Z0-9_:]*) .*)");
  std::map<std::string, double> samples;
  std::map<std::string, std::string> types;
  std::istringstream lines(body);
  std::string line;
  while (std::getline(lines, line)) {
    std::smatch m;
    if (std::regex_match(line, m, kComment)) {
      if (m[1] == "TYPE") types[m[2]] = line.substr(line.rfind(' ') + 1);
      continue;
    }
    EXPECT_TRUE(std::regex_match(line, m, kSample)) << "not exposition format: " << line;
    if (m.empty()) continue;
    std::string family = m[1];
    for (const char* suffix : {"_bucket", "_sum", "_count"}) {
      const std::string s = suffix;
      if (types.count(family) == 0 && family.size() > s.size() &&
          family.compare(family.size() - s.size(), s.size(), s) == 0) {
        family.resize(family.size() - s.size());
      }
    }
    EXPECT_EQ(types.count(family), 1u) << "no # TYPE before " << line;
    const std::string value = m[5];
    samples[line.substr(0, line.size() - value.size() - 1)] =
        value == "+Inf" ? HUGE_VAL : std::stod(value);
  }
  return samples;
}

using Metrics = testing::FirstOrderPlantServer;

TEST_F(Metrics, ScrapeParsesAndCounts) {
  ServerConfig config = Config();
  config.http_listen = "127.0.0.1:0";
  ASSERT_NO_FATAL_FAILURE(StartWithModel(1500, config));
  ASSERT_NE(server_->server(), nullptr);
  const int http_port = server_->server()->http_port();
  ASSERT_GT(http_port, 0);
  for (int horizon : {5, 6, 0}) {  // two good, one INVALID_ARGUMENT
    fmpc::v1::PredictRequest r = testing::PredictRequestOf("plant", horizon, "u", 0.5);
    (void)testing::StatusOf(*op_, op_->control(), &fmpc::v1::Control::Stub::Predict, r);
  }
  for (double y : {5.0, 6.0}) {
    fmpc::v1::OptimizeMoveRequest r = testing::MoveRequestOf("plant", "y", y);
    ASSERT_TRUE(
        testing::StatusOf(*op_, op_->control(), &fmpc::v1::Control::Stub::OptimizeMove, r).ok());
  }

  const std::string answer = Http(http_port, "GET", "/metrics");
  ASSERT_THAT(answer, HasSubstr("HTTP/1.1 200 OK"));
  EXPECT_THAT(answer, HasSubstr("Content-Type: text/plain; version=0.0.4"));
  const std::string body = answer.substr(answer.find("\r\n\r\n") + 4);
  const std::map<std::string, double> m = ParseExposition(body);
  auto at = [&m](const std::string& key) {
    auto it = m.find(key);
    EXPECT_NE(it, m.end()) << "missing " << key;
    return it == m.end() ? -1.0 : it->second;
  };
  EXPECT_EQ(at(R"(fmpc_rpc_requests_total{method="/fmpc.v1.Control/Predict",code="OK"})"), 2);
  EXPECT_EQ(
      at(R"(fmpc_rpc_requests_total{method="/fmpc.v1.Control/Predict",code="INVALID_ARGUMENT"})"),
      1);
  EXPECT_EQ(at(R"(fmpc_rpc_requests_total{method="/fmpc.v1.Control/OptimizeMove",code="OK"})"), 2);
  EXPECT_EQ(at(R"(fmpc_rpc_duration_seconds_count{method="/fmpc.v1.Control/Predict"})"), 3);
  EXPECT_EQ(at(R"(fmpc_rpc_duration_seconds_bucket{method="/fmpc.v1.Control/Predict",le="+Inf"})"),
            3);
  EXPECT_GT(at(R"(fmpc_rpc_duration_seconds_sum{method="/fmpc.v1.Control/Predict"})"), 0.0);
  EXPECT_EQ(at("fmpc_ingest_samples_total"), static_cast<double>(history_accepted_));
  double solves = 0.0;
  for (const auto& [key, value] : m) {
    if (key.rfind("fmpc_solves_total{", 0) == 0) solves += value;
  }
  EXPECT_EQ(solves, 2.0);
  EXPECT_GT(at("fmpc_solver_iterations_total"), 0.0);
  EXPECT_EQ(at(R"(fmpc_model_active_rule_set_version{model="plant"})"), 1);
  EXPECT_EQ(at("fmpc_models"), 1);
  EXPECT_GE(at(R"(fmpc_queue_depth{queue="storage"})"), 0.0);
  EXPECT_GE(at(R"(fmpc_queue_depth{queue="solver"})"), 0.0);
  // Buckets are cumulative.
  double previous = 0.0;
  for (const auto& [key, value] : m) {
    if (key.rfind(R"(fmpc_rpc_duration_seconds_bucket{method="/fmpc.v1.Control/Predict")", 0) !=
        0) {
      continue;
    }
    EXPECT_GE(value, 0.0);
    previous = std::max(previous, value);
  }
  EXPECT_EQ(previous, 3.0);

  EXPECT_THAT(Http(http_port, "POST", "/metrics"), HasSubstr("405"));
  EXPECT_THAT(Http(http_port, "GET", "/nothing"), HasSubstr("404"));
}

TEST_F(Metrics, HttpPortBeyondLoopbackNeedsInsecure) {
  ServerConfig config = Config();
  config.http_listen = "0.0.0.0:0";
  absl::Status refused = config.Validate();
  EXPECT_EQ(refused.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(refused.message()), HasSubstr("http_listen: '0.0.0.0:0' is reachable"));
  config.http_listen = "unix:/tmp/x";
  EXPECT_THAT(std::string(config.Validate().message()),
              HasSubstr("http_listen: must be host:port"));
  config.http_listen = "127.0.0.1:http";
  EXPECT_THAT(std::string(config.Validate().message()), HasSubstr("http_listen"));
}

}  // namespace
}  // namespace fmpc
