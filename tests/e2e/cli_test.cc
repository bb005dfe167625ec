// The `fmpc` CLI as people use it on a shell: the newest samples, ages instead of timestamps;
// importing a historian's own export.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <vector>

#include "absl/strings/str_split.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "client/timestamp.h"
#include "tests/e2e/e2e_server.h"

namespace fmpc {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;

// Table rows of `fmpc query` output (after the header and the rule).
std::vector<std::string> Rows(const std::string& output) {
  std::vector<std::string> lines = absl::StrSplit(output, '\n', absl::SkipEmpty());
  return lines.size() > 2 ? std::vector<std::string>(lines.begin() + 2, lines.end())
                          : std::vector<std::string>();
}

TEST(Cli, QueryNewestAndByAge) {
  testing::E2eServer e2e;
  ASSERT_TRUE(e2e.up());
  // 20 samples of y and u, one per second, the newest 5 s ago.
  const int64_t now = absl::ToUnixMicros(absl::Now());
  const int64_t t0 = (now / 1'000'000 - 25) * 1'000'000;
  ASSERT_TRUE(testing::IngestBatches(*e2e.historian, testing::FirstOrderPlantData(20, t0)).ok());

  testing::CommandResult last = testing::RunCommand(e2e.Cli("query y --last 3"));
  ASSERT_EQ(last.exit_code, 0) << last.output;
  const std::vector<std::string> rows = Rows(last.output);
  ASSERT_EQ(rows.size(), 3u) << last.output;
  EXPECT_THAT(rows[2], HasSubstr(FormatTimestampUs(t0 + 19'000'000)));  // newest last
  EXPECT_THAT(rows[0], HasSubstr(FormatTimestampUs(t0 + 17'000'000)));

  testing::CommandResult oldest = testing::RunCommand(e2e.Cli("query y --limit 2"));
  ASSERT_EQ(oldest.exit_code, 0) << oldest.output;
  EXPECT_THAT(oldest.output, HasSubstr(FormatTimestampUs(t0)));

  // Samples of the last 15 s: stamps t0 + 10 … t0 + 19 s, give or take the second the CLI starts.
  testing::CommandResult recent = testing::RunCommand(e2e.Cli("query y --from -15s --json"));
  ASSERT_EQ(recent.exit_code, 0) << recent.output;
  EXPECT_THAT(recent.output, HasSubstr("\"points\""));
  EXPECT_THAT(recent.output, Not(HasSubstr(FormatTimestampUs(t0 + 5'000'000))));
  testing::CommandResult old = testing::RunCommand(e2e.Cli("query y --from -1h --to -10m"));
  ASSERT_EQ(old.exit_code, 0) << old.output;
  EXPECT_TRUE(Rows(old.output).empty()) << old.output;

  testing::CommandResult bad = testing::RunCommand(e2e.Cli("query y --from -1w"));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_THAT(bad.output, HasSubstr("--from: expected"));
  testing::CommandResult both = testing::RunCommand(e2e.Cli("query y --last 2 --limit 2"));
  EXPECT_EQ(both.exit_code, 2) << both.output;
}

// Several tags side by side: one row per instant, one column per tag.
TEST(Cli, QueryAlignsSeveralTags) {
  testing::E2eServer e2e;
  ASSERT_TRUE(e2e.up());
  ASSERT_TRUE(testing::IngestBatches(*e2e.historian, testing::FirstOrderPlantData(4)).ok());
  testing::CommandResult both = testing::RunCommand(e2e.Cli("query y u"));
  ASSERT_EQ(both.exit_code, 0) << both.output;
  const std::vector<std::string> lines = absl::StrSplit(both.output, '\n', absl::SkipEmpty());
  ASSERT_EQ(lines.size(), 6u) << both.output;  // header, rule, 4 instants
  EXPECT_THAT(lines[0], ::testing::MatchesRegex("TIME +y +u *"));
  // t = 1 s: y = 0.9 · 2 + 0.8 · u0, u0 the first input level of the data set.
  const std::vector<std::string> row = absl::StrSplit(lines[3], ' ', absl::SkipEmpty());
  ASSERT_EQ(row.size(), 3u) << lines[3];
  EXPECT_EQ(row[0], FormatTimestampUs(1'000'000));
}

// A wide export as a historian writes it (BOM, local times, OPC DA qualities) and an epoch-
// seconds file, imported with `fmpc ingest --csv`, read back at the right instants; a file whose
// time unit cannot be told is refused naming the line, and nothing of it is stored.
TEST(CsvImport, CliImportsAHistorianExport) {
  testing::E2eServer e2e;
  ASSERT_TRUE(e2e.up());
  const std::string wide = e2e.dir.path() + "/wide.csv";
  std::ofstream(wide) << "\xEF\xBB\xBF"
                         "Date/Time,TI-201,HIC-201.OP,TI-201.Quality\r\n"
                         "2026-12-20 15:00:00,41.5,55,192\r\n"
                         "2026-12-20 15:00:10,41.7,56,24\r\n";
  testing::CommandResult imported =
      testing::RunCommand(e2e.Cli("ingest --csv " + wide + " --tz Europe/Berlin"));
  ASSERT_EQ(imported.exit_code, 0) << imported.output;
  testing::CommandResult rows = testing::RunCommand(e2e.Cli("query TI-201"));
  ASSERT_EQ(rows.exit_code, 0) << rows.output;
  EXPECT_THAT(rows.output, HasSubstr("2026-12-20T14:00:00.000000Z"));  // 15:00 CET
  EXPECT_THAT(rows.output, HasSubstr("41.5"));
  EXPECT_THAT(rows.output, HasSubstr("BAD"));  // OPC DA 24: comm failure

  const std::string seconds = e2e.dir.path() + "/seconds.csv";
  std::ofstream(seconds) << "tag,timestamp,value\nFI-7,1797775200,3.5\n";
  ASSERT_EQ(testing::RunCommand(e2e.Cli("ingest --csv " + seconds)).exit_code, 0);
  testing::CommandResult fi = testing::RunCommand(e2e.Cli("query FI-7"));
  EXPECT_THAT(fi.output, HasSubstr("2026-12-20T14:00:00.000000Z")) << fi.output;

  const std::string ambiguous = e2e.dir.path() + "/ambiguous.csv";
  std::ofstream(ambiguous) << "tag,timestamp,value\nFI-8,1000,1\n";
  testing::CommandResult refused = testing::RunCommand(e2e.Cli("ingest --csv " + ambiguous));
  EXPECT_EQ(refused.exit_code, 1) << refused.output;
  EXPECT_THAT(refused.output,
              HasSubstr("ambiguous.csv:2: timestamp: the unit of 1000 is ambiguous"));
  EXPECT_THAT(testing::RunCommand(e2e.Cli("query FI-8")).output, HasSubstr("NOT_FOUND"));
  ASSERT_EQ(testing::RunCommand(e2e.Cli("ingest --csv " + ambiguous + " --time-unit s")).exit_code,
            0);
  EXPECT_THAT(testing::RunCommand(e2e.Cli("query FI-8")).output,
              HasSubstr("1970-01-01T00:16:40.000000Z"));
}

// `fmpc predict --window-file --plan-file` and `fmpc move --window-file`: the window and the plan
// come from CSV files instead of the historian and the command line.
TEST(Cli, PredictAndMoveFromFiles) {
  testing::E2eServer e2e;
  ASSERT_TRUE(e2e.up());
  ASSERT_TRUE(testing::IngestBatches(*e2e.historian, testing::FirstOrderPlantData(3000)).ok());
  ASSERT_TRUE(testing::CreateModel(*e2e.admin, testing::FirstOrderModel("plant")).ok());
  ASSERT_TRUE(testing::Rebuild(*e2e.admin, "plant").ok());
  // y_{k+1} = 0.9 y_k + 0.8 u_k: from y = 5 with u = 0.5 held, 4.9, 4.81, 4.729.
  const std::string window = e2e.dir.path() + "/window.csv";
  std::ofstream(window) << "timestamp,y,u\n"
                           "1970-01-01T00:00:10Z,5,0.5\n"
                           "1970-01-01T00:00:11Z,5,\n";  // u_k is the move: no value
  const std::string plan = e2e.dir.path() + "/plan.csv";
  std::ofstream(plan) << "u\n0.5\n";
  testing::CommandResult predicted = testing::RunCommand(e2e.Cli(
      "predict plant --horizon 3 --window-file " + window + " --plan-file " + plan + " --json"));
  ASSERT_EQ(predicted.exit_code, 0) << predicted.output;
  EXPECT_THAT(predicted.output, HasSubstr("\"window_end_timestamp_us\": \"11000000\""));
  const std::string values = predicted.output.substr(predicted.output.find("\"values\""));
  const double first = std::stod(values.substr(values.find('[') + 1));
  EXPECT_NEAR(first, 4.9, 0.15) << predicted.output;

  testing::CommandResult moved =
      testing::RunCommand(e2e.Cli("move plant --setpoint y=6 --window-file " + window + " --json"));
  ASSERT_EQ(moved.exit_code, 0) << moved.output;
  EXPECT_THAT(moved.output, HasSubstr("\"move\""));

  std::ofstream(plan) << "u\n0.5\nopen\n";
  testing::CommandResult bad = testing::RunCommand(
      e2e.Cli("predict plant --horizon 3 --window-file " + window + " --plan-file " + plan));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_THAT(bad.output, HasSubstr("plan.csv:3: column 1 (u): expected a number, got 'open'"));
  testing::CommandResult none = testing::RunCommand(e2e.Cli("predict plant --horizon 3"));
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_THAT(none.output, HasSubstr("--input or --plan-file"));
}

}  // namespace
}  // namespace fmpc
