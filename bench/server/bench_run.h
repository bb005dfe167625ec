// For the tests that run the real fmpc-bench binary (FMPC_BENCH_BINARY, defined by their
// targets): one run of it, and the one JSON line its --json prints, read with protobuf's JSON
// parser.
#ifndef FMPC_BENCH_SERVER_BENCH_RUN_H_
#define FMPC_BENCH_SERVER_BENCH_RUN_H_

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

namespace fmpc::testing {

struct BenchRun {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr, when kept
};

// fmpc-bench with `args`: stdout captured; stderr written to `err_path` and read back, or
// dropped when `err_path` is empty.
inline BenchRun RunBench(const std::string& args, const std::string& err_path = "") {
  const std::string command = std::string(FMPC_BENCH_BINARY) + " " + args + " 2>" +
                              (err_path.empty() ? "/dev/null" : err_path);
  BenchRun result;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return result;
  std::array<char, 4096> buffer{};
  while (std::fgets(buffer.data(), static_cast<int>(buffer.size()), pipe) != nullptr) {
    result.out += buffer.data();
  }
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (!err_path.empty()) {
    std::ifstream in(err_path);
    std::stringstream text;
    text << in.rdbuf();
    result.err = text.str();
  }
  return result;
}

// The report of `out`, which must be exactly one line of JSON.
inline google::protobuf::Struct ParseJsonLine(const std::string& out) {
  google::protobuf::Struct parsed;
  EXPECT_EQ(std::count(out.begin(), out.end(), '\n'), 1) << "expected exactly one line: " << out;
  const auto status = google::protobuf::util::JsonStringToMessage(out, &parsed);
  EXPECT_TRUE(status.ok()) << status.ToString() << " in: " << out;
  return parsed;
}

// The number at `key` of a report (a test failure and -1 when it is missing).
inline double Number(const google::protobuf::Struct& s, const std::string& key) {
  const auto it = s.fields().find(key);
  EXPECT_NE(it, s.fields().end()) << "missing key " << key;
  return it == s.fields().end() ? -1.0 : it->second.number_value();
}

}  // namespace fmpc::testing

#endif  // FMPC_BENCH_SERVER_BENCH_RUN_H_
