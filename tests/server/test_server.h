// A real fmpc-server in the test process: a fresh SQLite file in a temp dir, listening on a
// kernel-chosen loopback port, and a client Connection to it. No mocks of gRPC or SQLite.
#ifndef FMPC_TESTS_SERVER_TEST_SERVER_H_
#define FMPC_TESTS_SERVER_TEST_SERVER_H_

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include "client/connection.h"
#include "server/config.h"
#include "server/server.h"

namespace fmpc::testing {

inline constexpr char kHistorianToken[] = "historian-token-0123456789";
inline constexpr char kOperatorToken[] = "operator-token-0123456789";
inline constexpr char kAdminToken[] = "admin-token-0123456789abcd";

// A fresh directory, removed with everything in it when the object goes away.
class TempDir {
 public:
  TempDir() {
    std::string pattern = (std::filesystem::temp_directory_path() / "fmpc-test-XXXXXX").string();
    EXPECT_NE(mkdtemp(pattern.data()), nullptr);
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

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

}  // namespace fmpc::testing

#endif  // FMPC_TESTS_SERVER_TEST_SERVER_H_
