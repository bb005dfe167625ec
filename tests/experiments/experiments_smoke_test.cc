// Experiments.SmokeAll: every experiment of `fmpc-plant experiment` at reduced length (--quick)
// through a private fmpc-server started by the command itself; the CSV, PNG and JSON of each
// exist and every metric in the JSON is a finite number. Bad inputs: an unknown NAME and a
// missing server binary fail with a message and a non-zero exit code. ClosedLoop.*: a published
// figure's claim, through the same command at full length.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "nlohmann/json.hpp"

namespace {

struct Result {
  int exit_code = -1;
  std::string output;
};

Result RunShell(const std::string& command) {
  Result r;
  FILE* p = ::popen((command + " 2>&1").c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p) != nullptr) r.output += buf;
  const int status = ::pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class TempDir {
 public:
  TempDir() {
    char pattern[] = "/tmp/fmpc-experiments-test-XXXXXX";
    path_ = ::mkdtemp(pattern);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

nlohmann::json ParseFile(const std::string& path) {
  nlohmann::json json = nlohmann::json::parse(ReadAll(path), nullptr, /*allow_exceptions=*/false);
  EXPECT_FALSE(json.is_discarded()) << path << " is not JSON";
  return json;
}

// Counts the members named in `keys` at any depth of `json`; fails on a value that is not a
// finite number (null: a non-finite metric).
int CheckFinite(const nlohmann::json& json, const std::set<std::string>& keys,
                const std::string& file) {
  int found = 0;
  if (json.is_object()) {
    for (const auto& [key, value] : json.items()) {
      if (keys.count(key) != 0) {
        EXPECT_TRUE(value.is_number() && std::isfinite(value.get<double>()))
            << file << ": " << key << " = " << value.dump();
        ++found;
      }
      found += CheckFinite(value, keys, file);
    }
  } else if (json.is_array()) {
    for (const nlohmann::json& element : json) found += CheckFinite(element, keys, file);
  }
  return found;
}

// The server the command starts: $FMPC_SERVER_BINARY when set (fmpc-plant reads it), else the
// build tree's.
std::string ServerFlag() {
  const char* env = std::getenv("FMPC_SERVER_BINARY");
  if (env != nullptr && *env != '\0') return "";
  return std::string(" --server-binary ") + FMPC_SERVER_BINARY_PATH;
}

TEST(Experiments, SmokeAll) {
  TempDir dir;
  const Result r = RunShell(std::string(FMPC_PLANT_BINARY) + " experiment all --quick --out " +
                            dir.path() + ServerFlag());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const char* names[] = {"fig5",  "fig6",  "table3", "fig7",  "fig8", "fig9",
                         "fig10", "fig11", "fig12",  "fig13", "fig14"};
  for (const char* name : names) {
    const std::string base = dir.path() + "/" + name;
    for (const char* ext : {".csv", ".png", ".json"}) {
      EXPECT_TRUE(std::filesystem::exists(base + ext)) << base + ext;
      if (std::filesystem::exists(base + ext)) {
        EXPECT_GT(std::filesystem::file_size(base + ext), 0u) << base + ext;
      }
    }
    const nlohmann::json json = ParseFile(base + ".json");
    const std::string file = std::string(name) + ".json";
    if (std::string(name) == "fig5") {
      EXPECT_GE(CheckFinite(json, {"fractal_rules", "incremental_rules", "removed_overall"}, file),
                4);
    } else if (std::string(name) == "fig6") {
      EXPECT_GE(CheckFinite(json, {"R", "S_outputs", "S_joint"}, file), 12);
    } else if (std::string(name) == "table3") {
      EXPECT_EQ(
          CheckFinite(json, {"R_memory_MB", "S_memory_MB", "R_cpu_per_move_s", "S_cpu_per_move_s"},
                      file),
          16);
    } else if (std::string(name) == "fig10") {
      EXPECT_EQ(CheckFinite(json, {"fractal", "raw"}, file), 2);
    } else {
      EXPECT_GE(CheckFinite(json, {"iae", "ise", "max_deviation", "settling_time", "travel"}, file),
                10)
          << json.dump();
    }
    // One summary line per experiment on stdout.
    EXPECT_NE(r.output.find(std::string(name) + " |"), std::string::npos) << name;
  }
}

// --seeds N repeats a closed-loop figure with the identification excited afresh: offset 0 as
// without the option, offset 1 in seeds/1/, and NAME_seeds.json with every controller's IAE per
// seed, the median and the worst. A figure that is not a closed loop is refused.
TEST(Experiments, SeedsReportMedianAndWorst) {
  TempDir dir;
  const Result r =
      RunShell(std::string(FMPC_PLANT_BINARY) + " experiment fig12 --quick --seeds 2 " + "--out " +
               dir.path() + ServerFlag());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(std::filesystem::exists(dir.path() + "/fig12.json"));
  const nlohmann::json second = ParseFile(dir.path() + "/seeds/1/fig12.json");
  EXPECT_EQ(second.value(nlohmann::json::json_pointer("/identification/seed_offset"), -1), 1)
      << second.dump();
  const nlohmann::json summary = ParseFile(dir.path() + "/fig12_seeds.json");
  // Two controllers (fractal and raw), one output each: two IAE lists of two values.
  int lists = 0;
  for (const nlohmann::json& controller : summary.value("controllers", nlohmann::json::array())) {
    for (const nlohmann::json& output : controller.value("outputs", nlohmann::json::array())) {
      const nlohmann::json iae = output.value("iae", nlohmann::json::array());
      ASSERT_EQ(iae.size(), 2u) << summary.dump();
      const double a = iae[0].get<double>(), b = iae[1].get<double>();
      EXPECT_DOUBLE_EQ(output.value("median", 0.0), 0.5 * (a + b)) << summary.dump();
      EXPECT_DOUBLE_EQ(output.value("worst", 0.0), std::max(a, b)) << summary.dump();
      if (lists == 0) {
        EXPECT_NE(a, b) << "the second seed identified the same model: " << summary.dump();
      }
      ++lists;
    }
  }
  EXPECT_EQ(lists, 2) << summary.dump();
  EXPECT_NE(r.output.find("fig12 2 seeds | fractal NMPC"), std::string::npos) << r.output;

  const Result refused = RunShell(std::string(FMPC_PLANT_BINARY) + " experiment fig5 --seeds 2 " +
                                  "--out " + dir.path() + ServerFlag());
  EXPECT_NE(refused.exit_code, 0);
  EXPECT_NE(refused.output.find("--seeds"), std::string::npos) << refused.output;
}

// The published Fig. 8 at full length through the service (one identification, the figure's
// spec): under 8 % measurement noise the fractal NMPC beats the best-tuned PID and the same model
// run with the paper's estimation, and at least 95 % of its moves come from a full solve.
TEST(ClosedLoop, FractalNmpcBeatsPidUnderNoise) {
  TempDir dir;
  const Result r = RunShell(std::string(FMPC_PLANT_BINARY) + " experiment fig8 --out " +
                            dir.path() + ServerFlag());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const nlohmann::json fig8 = ParseFile(dir.path() + "/fig8.json");
  auto iae_of = [&](const nlohmann::json& list, const std::string& label) {
    for (const nlohmann::json& c : list) {
      if (c.value("label", "") == label) return c["outputs"][0].value("iae", NAN);
    }
    ADD_FAILURE() << "no controller " << label << " in " << fig8.dump();
    return NAN;
  };
  const nlohmann::json& controllers = fig8["controllers"];
  const double fractal = iae_of(controllers, "fractal NMPC");
  const double pid = iae_of(controllers, "PID");
  const double paper =
      iae_of(fig8["ablation"], "fractal NMPC, the paper's estimation (NONE, moves nearly free)");
  std::printf("Fig. 8 IAE: fractal NMPC %.3f, PID %.3f, the paper's estimation %.3f\n", fractal,
              pid, paper);
  EXPECT_LT(fractal, pid);
  EXPECT_LT(fractal, paper);
  for (const nlohmann::json& c : controllers) {
    if (c.value("label", "") != "fractal NMPC") continue;
    const int moves = c.value("moves", 0);
    ASSERT_GT(moves, 0);
    EXPECT_GE(c["moves_by_rung"].value("full_solve", 0), 0.95 * moves) << c.dump();
  }
}

// Column `name` of a figure's CSV (header row first, comma-separated numbers).
std::vector<double> CsvColumn(const std::string& path, const std::string& name) {
  std::istringstream in(ReadAll(path));
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  for (std::istringstream h(line); std::getline(h, line, ',');) header.push_back(line);
  const auto at = std::find(header.begin(), header.end(), name);
  if (at == header.end()) {
    ADD_FAILURE() << "no column " << name << " in " << path;
    return {};
  }
  const size_t column = static_cast<size_t>(at - header.begin());
  std::vector<double> values;
  while (std::getline(in, line)) {
    std::istringstream row(line);
    std::string cell;
    for (size_t i = 0; i <= column; ++i) std::getline(row, cell, ',');
    values.push_back(std::stod(cell));
  }
  return values;
}

// The published Fig. 11 at full length through the service: the fractal NMPC (the smooth χ the
// column's loops plot) removes the feed step's offset — mean |x_D − set point| over the last
// 20 % of the run at most 1e-4 — with a lower IAE than the tuned PI, every move from a full solve.
TEST(ClosedLoop, OffsetFreeColumn) {
  TempDir dir;
  const Result r = RunShell(std::string(FMPC_PLANT_BINARY) + " experiment fig11 --out " +
                            dir.path() + ServerFlag());
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const std::vector<double> x_d = CsvColumn(dir.path() + "/fig11.csv", "fractal NMPC:x_D");
  const std::vector<double> set_point = CsvColumn(dir.path() + "/fig11.csv", "setpoint_x_D");
  ASSERT_EQ(x_d.size(), set_point.size());
  ASSERT_GT(x_d.size(), 100u);
  const size_t from = x_d.size() * 4 / 5;
  double sum = 0.0;
  for (size_t k = from; k < x_d.size(); ++k) sum += std::abs(x_d[k] - set_point[k]);
  const double mean_error = sum / static_cast<double>(x_d.size() - from);
  const nlohmann::json fig11 = ParseFile(dir.path() + "/fig11.json");
  double fractal = NAN, pi = NAN;
  for (const nlohmann::json& c : fig11["controllers"]) {
    const double iae = c["outputs"][0].value("iae", NAN);
    if (c.value("label", "") == "fractal NMPC") {
      fractal = iae;
      EXPECT_EQ(c["moves_by_rung"].value("full_solve", 0), c.value("moves", -1)) << c.dump();
    }
    if (c.value("label", "") == "PI") pi = iae;
  }
  std::printf("Fig. 11: mean |error| over the last 20 %% %.3g; IAE fractal NMPC %.4f, PI %.4f\n",
              mean_error, fractal, pi);
  EXPECT_LE(mean_error, 1e-4);
  EXPECT_LT(fractal, pi);
}

TEST(Experiments, UnknownNameAndMissingServerFail) {
  TempDir dir;
  const Result unknown = RunShell(std::string(FMPC_PLANT_BINARY) + " experiment fig99 --out " +
                                  dir.path() + ServerFlag());
  EXPECT_NE(unknown.exit_code, 0);
  EXPECT_NE(unknown.output.find("fig99"), std::string::npos) << unknown.output;
  const Result missing = RunShell(std::string(FMPC_PLANT_BINARY) + " experiment fig7 --out " +
                                  dir.path() + " --server-binary /nonexistent/fmpc-server");
  EXPECT_NE(missing.exit_code, 0);
  EXPECT_NE(missing.output.find("--server-binary"), std::string::npos) << missing.output;
}

}  // namespace
