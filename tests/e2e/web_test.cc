// The operator page on the HTTP port, read by a real browser: headless Chromium (Debian's
// `chromium`) loads it after the heater has run in closed loop through `fmpc loop`, and the DOM
// it renders holds the values the gRPC API gives for the same model — the newest move, its
// status and coverage, the newest measurement, the active rule-set version. The gateway under
// the page is exercised directly too: read-only methods only, tokens as for gRPC, errors as JSON.
// A screenshot goes to <build>/test-artifacts/operator_page.png.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <regex>
#include <string>

#include "absl/strings/str_cat.h"
#include "fmpc/v1/control.pb.h"
#include "fmpc/v1/historian.pb.h"
#include "tests/e2e/e2e_server.h"
#include "tests/e2e/heater_loop.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

std::string Chromium() {
  for (const char* path : {"/usr/bin/chromium", "/usr/bin/chromium-browser"}) {
    if (std::filesystem::exists(path)) return path;
  }
  return "";
}

// The text and data-value of the element with `id` in a dumped DOM ("" when absent).
std::string DataValue(const std::string& dom, const std::string& id) {
  const std::regex re("id=\"" + std::regex_replace(id, std::regex(R"([.\-])"), R"(\$&)") +
                      "\"[^>]*data-value=\"([^\"]*)\"");
  std::smatch m;
  return std::regex_search(dom, m, re) ? m[1].str() : "";
}
std::string Text(const std::string& dom, const std::string& id) {
  const std::regex re("id=\"" + std::regex_replace(id, std::regex(R"([.\-])"), R"(\$&)") +
                      "\"[^>]*>([^<]*)<");
  std::smatch m;
  return std::regex_search(dom, m, re) ? m[1].str() : "";
}

std::string Curl(const std::string& args) {
  return testing::RunCommand("curl -s -S -w ' HTTP=%{http_code}' " + args).output;
}

TEST(Web, OperatorPageShowsLiveLoop) {
  const std::string chromium = Chromium();
  if (chromium.empty()) {
    GTEST_SKIP() << "no chromium on this machine (deploy/install-deps.sh installs it): the "
                    "operator page is not tested here";
  }
  testing::E2eServer e2e([](ServerConfig* c) { c->http_listen = "127.0.0.1:0"; });
  ASSERT_TRUE(e2e.up());
  const int http = e2e.server.server()->http_port();
  ASSERT_GT(http, 0);
  ASSERT_TRUE(testing::PrepareHeaterModel(e2e));
  testing::CommandResult ran = testing::RunHeaterLoop(e2e, e2e.dir.path() + "/loop");
  ASSERT_EQ(ran.exit_code, 0) << ran.output;

  // What the gRPC API says now.
  fmpc::v1::ListMovesResponse moves;
  ASSERT_TRUE(e2e.ListMoves("heater", 1, &moves).ok());
  ASSERT_EQ(moves.moves_size(), 1);
  const fmpc::v1::OptimizeMoveResponse& newest = moves.moves(0).response();
  fmpc::v1::QueryRequest query;
  query.add_tags("TI-201");
  query.set_order(fmpc::v1::QUERY_ORDER_DESCENDING);
  query.set_limit(1);
  fmpc::v1::QueryResponse measured;
  ASSERT_TRUE(CallUnary(*e2e.admin, e2e.admin->historian(), &fmpc::v1::Historian::Stub::Query,
                        query, &measured)
                  .ok());
  ASSERT_EQ(measured.series(0).points_size(), 1);

  // The page, as a browser renders it (token in the fragment: never sent to the server; admin,
  // the role that reads both the historian and the moves).
  const std::string url = absl::StrCat("http://127.0.0.1:", http, "/#token=", testing::kAdminToken);
  const std::string profile = e2e.dir.path() + "/chromium";
  const std::string flags =
      absl::StrCat(chromium,
                   " --headless=new --no-sandbox --disable-gpu --disable-dev-shm-usage "
                   "--no-first-run --user-data-dir=",
                   profile, " --virtual-time-budget=6000 ");
  // Chromium's own complaints (no D-Bus in a container) go to a file, the DOM to the pipe.
  const std::string noise = absl::StrCat(" 2>> ", e2e.dir.path(), "/chromium.err");
  testing::CommandResult dom =
      testing::RunCommand("(" + flags + "--dump-dom '" + url + "'" + noise + ")");
  ASSERT_EQ(dom.exit_code, 0) << dom.output;
  const std::string& page = dom.output;
  EXPECT_EQ(Text(page, "health"), "SERVING") << page.substr(0, 4000);
  EXPECT_EQ(Text(page, "model-count"), "1");
  EXPECT_EQ(Text(page, "version-heater"), "rule set v1");
  const std::string move = DataValue(page, "move-heater-HIC-201.OP");
  ASSERT_FALSE(move.empty()) << page.substr(0, 4000);
  EXPECT_NEAR(std::stod(move), newest.move(0).value(),
              1e-9 * (1 + std::abs(newest.move(0).value())));
  EXPECT_EQ(
      Text(page, "status-heater"),
      fmpc::v1::SolverStatus_Name(newest.summary().status()).substr(strlen("SOLVER_STATUS_")));
  EXPECT_EQ(Text(page, "rung-heater"),
            fmpc::v1::FallbackRung_Name(newest.summary().rung()).substr(strlen("FALLBACK_RUNG_")));
  EXPECT_NEAR(std::stod(DataValue(page, "coverage-heater")), newest.coverage(0), 1e-12);
  const std::string y = DataValue(page, "measured-heater-TI-201");
  ASSERT_FALSE(y.empty());
  EXPECT_NEAR(std::stod(y), measured.series(0).points(0).value(), 1e-9 * 100);
  EXPECT_NEAR(std::stod(DataValue(page, "setpoint-heater-TI-201")), 60.0, 1e-9);
  // Trends: one trace per kind in the output's panel, the rule-set table with the version.
  EXPECT_THAT(page, HasSubstr("class=\"trace-measured\""));
  EXPECT_THAT(page, HasSubstr("class=\"trace-setpoint\""));
  EXPECT_THAT(page, HasSubstr("class=\"trace-predicted\""));
  EXPECT_THAT(page, HasSubstr("class=\"trace-move\""));
  EXPECT_THAT(page, HasSubstr("id=\"ruleset-heater-1\""));
  EXPECT_THAT(page, ::testing::Not(HasSubstr("http://cdn")));

  const std::string artifacts = std::string(FMPC_BINARY_DIR) + "/test-artifacts";
  std::filesystem::create_directories(artifacts);
  const std::string png = artifacts + "/operator_page.png";
  std::filesystem::remove(png);
  testing::CommandResult shot = testing::RunCommand(
      "(" + flags + "--window-size=1280,1400 --screenshot=" + png + " '" + url + "'" + noise + ")");
  ASSERT_EQ(shot.exit_code, 0) << shot.output;
  ASSERT_TRUE(std::filesystem::exists(png)) << shot.output;
  EXPECT_GT(std::filesystem::file_size(png), 20'000u);  // a page, not a blank frame
  std::printf("operator page screenshot: %s\n", png.c_str());
}

TEST(Web, GatewayServesReadOnlyMethodsWithTheCallersToken) {
  testing::E2eServer e2e([](ServerConfig* c) { c->http_listen = "127.0.0.1:0"; });
  ASSERT_TRUE(e2e.up());
  const std::string base = absl::StrCat("http://127.0.0.1:", e2e.server.server()->http_port());
  const std::string bearer =
      absl::StrCat("-H 'Authorization: Bearer ", testing::kOperatorToken, "' ");
  // The page itself needs no token; the data does.
  EXPECT_THAT(Curl(base + "/"), HasSubstr("HTTP=200"));
  EXPECT_THAT(Curl(base + "/"), HasSubstr("<title>fmpc-server"));
  const std::string anonymous =
      Curl("-X POST -d '{}' " + base + "/api/v1/fmpc.v1.Models/ListModels");
  EXPECT_THAT(anonymous, HasSubstr("HTTP=401"));
  EXPECT_THAT(anonymous, HasSubstr("\"code\":\"UNAUTHENTICATED\""));
  EXPECT_THAT(Curl("-X POST -d '{}' " + bearer + base + "/api/v1/fmpc.v1.Models/ListModels"),
              HasSubstr("{\"models\":[]} HTTP=200"));
  // The role table of the gRPC API holds: an operator does not read the historian.
  EXPECT_THAT(
      Curl("-X POST -d '{\"tags\": [\"x\"]}' " + bearer + base + "/api/v1/fmpc.v1.Historian/Query"),
      HasSubstr("HTTP=403"));
  // Unknown model: the gRPC status, named.
  const std::string missing = Curl("-X POST -d '{\"model\": \"nope\"}' " + bearer + base +
                                   "/api/v1/fmpc.v1.Control/ListMoves");
  EXPECT_THAT(missing, HasSubstr("HTTP=404"));
  EXPECT_THAT(missing, HasSubstr("nope"));
  // A body that is not the request message: 400 naming the method.
  const std::string bad =
      Curl("-X POST -d '{\"modle\": 1}' " + bearer + base + "/api/v1/fmpc.v1.Control/ListMoves");
  EXPECT_THAT(bad, HasSubstr("HTTP=400"));
  EXPECT_THAT(bad, HasSubstr("not a JSON ListMovesRequest for fmpc.v1.Control/ListMoves"));
  // Nothing that changes state is reachable, and the routes take POST only.
  EXPECT_THAT(Curl("-X POST -d '{}' " + bearer + base + "/api/v1/fmpc.v1.Control/OptimizeMove"),
              HasSubstr("HTTP=404"));
  EXPECT_THAT(Curl("-X POST -d '{}' " + bearer + base + "/api/v1/fmpc.v1.Models/DeleteModel"),
              HasSubstr("HTTP=404"));
  EXPECT_THAT(Curl(bearer + base + "/api/v1/fmpc.v1.Models/ListModels"), HasSubstr("HTTP=405"));
  // Bodies are bounded.
  const std::string big = e2e.dir.path() + "/big.json";
  ASSERT_EQ(testing::RunCommand("head -c 100000 /dev/zero | tr '\\0' ' ' > " + big).exit_code, 0);
  EXPECT_THAT(Curl("-X POST --data-binary @" + big + " " + bearer + base +
                   "/api/v1/fmpc.v1.Models/ListModels"),
              HasSubstr("HTTP=413"));
  // And the server is still up.
  EXPECT_THAT(Curl("-X POST -d '{}' " + bearer + base + "/api/v1/grpc.health.v1.Health/Check"),
              HasSubstr("{\"status\":\"SERVING\"} HTTP=200"));
}

}  // namespace
}  // namespace fmpc
