// Runs an executable of the build as a child process (through /bin/sh), capturing stdout and
// stderr together, for the end-to-end tests of the command-line tools.
#ifndef FMPC_TESTS_E2E_RUN_COMMAND_H_
#define FMPC_TESTS_E2E_RUN_COMMAND_H_

#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <string>

namespace fmpc::testing {

struct CommandResult {
  int exit_code = -1;  // -1: did not exit normally
  std::string output;  // stdout and stderr
};

inline CommandResult RunCommand(const std::string& command) {
  CommandResult r;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buffer{};
  size_t n = 0;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) r.output.append(buffer.data(), n);
  const int status = pclose(pipe);
  if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
  return r;
}

// The command line of the `fmpc` CLI (FMPC_CLI_BINARY) against a server on loopback `port`.
inline std::string CliCommand(int port, const std::string& token, const std::string& args) {
  return std::string(FMPC_CLI_BINARY) + " --server 127.0.0.1:" + std::to_string(port) +
         " --token " + token + " " + args;
}

}  // namespace fmpc::testing

#endif  // FMPC_TESTS_E2E_RUN_COMMAND_H_
