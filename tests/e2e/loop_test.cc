// `fmpc loop`, the DCS bridge over a pipe: the heater plant (`fmpc-plant pipe`) on one end, the
// real server behind the bridge, both connected through a FIFO by /bin/sh as a user would. The
// loop through the bridge controls as well as the same plant through the built-in DCS client,
// every move it answers is in the audit trail, and malformed lines are answered, not fatal.
#include <gmock/gmock.h>
#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "client/dcs_bridge.h"
#include "fmpc/v1/control.pb.h"
#include "fmpc/v1/loop.pb.h"
#include "plants/dcs/dcs_session.h"
#include "tests/e2e/e2e_server.h"
#include "tests/e2e/heater_loop.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;

std::vector<std::string> Lines(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

double JsonNumber(const google::protobuf::Struct& s, const std::string& key) {
  const auto it = s.fields().find(key);
  return it == s.fields().end() ? -1.0 : it->second.number_value();
}

TEST(Loop, HeaterThroughTheBridge) {
  testing::E2eServer e2e;
  ASSERT_TRUE(e2e.up());
  ASSERT_TRUE(testing::PrepareHeaterModel(e2e));
  const std::string dir = e2e.dir.path() + "/loop";
  testing::CommandResult ran = testing::RunHeaterLoop(e2e, dir);
  ASSERT_EQ(ran.exit_code, 0) << ran.output;
  const std::vector<std::string> loop_err = Lines(dir + "/loop.err");
  ASSERT_EQ(loop_err.size(), 1u);
  EXPECT_THAT(loop_err[0], HasSubstr("fmpc loop: "));

  // The plant's account of the run.
  std::vector<std::string> metrics_lines = Lines(dir + "/metrics.json");
  ASSERT_EQ(metrics_lines.size(), 1u);
  google::protobuf::Struct metrics;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(metrics_lines[0], &metrics).ok())
      << metrics_lines[0];
  const double holds = JsonNumber(metrics, "holds");
  const double moves = JsonNumber(metrics, "moves");
  EXPECT_EQ(holds, 0.0) << metrics_lines[0];  // the pre-roll fills the window before sample 0
  EXPECT_GT(moves, 100.0);
  const auto& outputs = metrics.fields().at("outputs").list_value();
  ASSERT_GE(outputs.values_size(), 1);
  const double loop_iae = JsonNumber(outputs.values(0).struct_value(), "iae");

  // Every answer is one LoopAnswer; every move is in the audit trail, the newest one last.
  std::vector<std::string> answers = Lines(dir + "/answers.log");
  ASSERT_EQ(static_cast<double>(answers.size()), JsonNumber(metrics, "lines"));
  absl::StatusOr<fmpc::v1::LoopAnswer> last = ParseLoopAnswer(answers.back());
  ASSERT_TRUE(last.ok()) << last.status();
  EXPECT_FALSE(last->hold()) << answers.back();
  ASSERT_EQ(last->move().count("HIC-201.OP"), 1u);
  fmpc::v1::ListMovesResponse audit;
  ASSERT_TRUE(e2e.ListMoves("heater", 1000, &audit).ok());
  int answered_moves = 0;
  for (const std::string& a : answers) answered_moves += ParseLoopAnswer(a)->hold() ? 0 : 1;
  EXPECT_GE(audit.moves_size(), answered_moves);
  ASSERT_GT(audit.moves_size(), 0);
  EXPECT_EQ(audit.moves(0).response().window_end_timestamp_us(), last->time_us());
  EXPECT_DOUBLE_EQ(audit.moves(0).response().move(0).value(), last->move().at("HIC-201.OP"));

  // The same scenario through the built-in DCS client (which also previews the set-point
  // schedule): the bridge loses nothing that matters.
  DcsRunOptions run;
  run.plant = "heater";
  run.scenario = "heater_setpoint";
  run.model = "heater";
  absl::StatusOr<DcsRunSummary> direct = RunThroughServer(*e2e.historian, *e2e.op, run);
  ASSERT_TRUE(direct.ok()) << direct.status();
  const double direct_iae = direct->result.outputs[0].iae;
  std::printf("heater_setpoint: IAE through `fmpc loop` %.1f, through the DCS client %.1f degC s\n",
              loop_iae, direct_iae);
  EXPECT_GT(loop_iae, 0.0);
  EXPECT_LE(loop_iae, 1.2 * direct_iae);
}

TEST(Loop, BadLinesAreAnsweredAndTheLoopGoesOn) {
  testing::E2eServer e2e;
  ASSERT_TRUE(e2e.up());
  ASSERT_TRUE(testing::IngestBatches(*e2e.historian, testing::FirstOrderPlantData(400)).ok());
  ASSERT_TRUE(testing::CreateModel(*e2e.admin, testing::FirstOrderModel("p")).ok());
  ASSERT_TRUE(testing::Rebuild(*e2e.admin, "p").ok());

  // Samples 400 … 403 of the same plant, one second apart, with bad lines between them.
  const std::string input = e2e.dir.path() + "/in.jsonl";
  {
    std::ofstream f(input);
    f << "{\"time_us\": 400000000, \"values\": {\"y\": 5.0, \"u\": 0.5}}\n"
      << "not json\n"
      << "{\"time_us\": 401000000, \"values\": {\"y\": 5.0}}\n"
      << "{\"time_us\": 401000000, \"values\": {\"y\": 5.0, \"u\": 0.5}, \"set_points\": "
         "{\"y\": 6.0}}\n"
      << "\n"
      << "{\"time_us\": 401000000, \"values\": {\"y\": 5.1, \"u\": 0.5}}\n"
      << "{\"time\": \"1970-01-01T00:06:42.2Z\", \"values\": {\"y\": 5.2, \"u\": 0.5}}\n";
  }
  testing::CommandResult ran =
      testing::RunCommand(absl::StrCat(e2e.Cli("loop p --setpoint y=5.5"), " < ", input));
  ASSERT_EQ(ran.exit_code, 0) << ran.output;
  std::vector<std::string> answers;
  std::istringstream out(ran.output);
  for (std::string line; std::getline(out, line);) {
    if (!line.empty() && line[0] == '{') answers.push_back(line);
  }
  ASSERT_EQ(answers.size(), 7u) << ran.output;
  std::vector<fmpc::v1::LoopAnswer> a;
  for (const std::string& line : answers) {
    absl::StatusOr<fmpc::v1::LoopAnswer> parsed = ParseLoopAnswer(line);
    ASSERT_TRUE(parsed.ok()) << line;
    a.push_back(*parsed);
  }
  EXPECT_FALSE(a[0].hold()) << answers[0];  // the stored history fills the window
  EXPECT_EQ(a[0].time_us(), 400000000);
  EXPECT_EQ(a[0].move().count("u"), 1u);
  EXPECT_TRUE(a[1].hold());
  EXPECT_THAT(a[1].error(), HasSubstr("INVALID_ARGUMENT: line: not a LoopSample"));
  EXPECT_EQ(a[1].line(), 2);
  EXPECT_TRUE(a[2].hold());
  EXPECT_THAT(a[2].error(), HasSubstr("values: no value for tag 'u'"));
  EXPECT_FALSE(a[3].hold()) << answers[3];  // a bad line stores nothing: 401 s is still new
  EXPECT_TRUE(a[4].hold());
  EXPECT_THAT(a[4].error(), HasSubstr("line: empty"));
  EXPECT_TRUE(a[5].hold());
  EXPECT_THAT(a[5].error(), HasSubstr("is not a sample period after"));
  EXPECT_FALSE(a[6].hold()) << answers[6];  // 402.2 s lands on the grid instant 402 s
  EXPECT_EQ(a[6].time_us(), 402000000);
  // The set point of line 4 stays in force: the move at 402 s is towards y = 6, above the
  // --setpoint 5.5 of the command line; the audit has it.
  fmpc::v1::ListMovesResponse audit;
  ASSERT_TRUE(e2e.ListMoves("p", 0, &audit).ok());
  ASSERT_EQ(audit.moves_size(), 3);
  ASSERT_EQ(audit.moves(0).set_points_size(), 1);
  EXPECT_DOUBLE_EQ(audit.moves(0).set_points(0).value(), 6.0);
  EXPECT_DOUBLE_EQ(audit.moves(2).set_points(0).value(), 5.5);
}

}  // namespace
}  // namespace fmpc
