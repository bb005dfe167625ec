// The server an end-to-end test runs against: a real fmpc-server in process on loopback with a
// fresh SQLite file and the deployed roles — the DCS ingests with the historian token and asks
// for moves with the operator token; the CLI uses the admin token.
#ifndef FMPC_TESTS_E2E_E2E_SERVER_H_
#define FMPC_TESTS_E2E_E2E_SERVER_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "fmpc/v1/control.grpc.pb.h"
#include "tests/e2e/run_command.h"
#include "tests/server/test_server.h"

namespace fmpc::testing {

struct E2eServer {
  // `adjust` may change the test configuration before the server starts (e.g. http_listen).
  explicit E2eServer(const std::function<void(ServerConfig*)>& adjust = nullptr)
      : server(Adjusted(TestConfig(dir.path(), /*with_tokens=*/true), adjust)) {
    if (server.server() == nullptr) return;
    historian = server.Connect(kHistorianToken);
    op = server.Connect(kOperatorToken);
    admin = server.Connect(kAdminToken);
  }
  bool up() { return server.server() != nullptr && historian && op && admin; }
  // The `fmpc` command line with `args`, as the admin.
  std::string Cli(const std::string& args) {
    return CliCommand(server.server()->port(), kAdminToken, args);
  }

  // Control.ListMoves of `model` as the admin, at most `limit` moves (0: the server's default).
  grpc::Status ListMoves(const std::string& model, int32_t limit,
                         fmpc::v1::ListMovesResponse* moves) {
    fmpc::v1::ListMovesRequest request;
    request.set_model(model);
    request.set_limit(limit);
    return CallUnary(*admin, admin->control(), &fmpc::v1::Control::Stub::ListMoves, request, moves);
  }

  static ServerConfig Adjusted(ServerConfig config,
                               const std::function<void(ServerConfig*)>& adjust) {
    if (adjust) adjust(&config);
    return config;
  }

  TempDir dir;
  TestServer server;
  std::unique_ptr<Connection> historian, op, admin;
};

}  // namespace fmpc::testing

#endif  // FMPC_TESTS_E2E_E2E_SERVER_H_
