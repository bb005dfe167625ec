// fmpc-server as a child process of the test: started with a command line, its stderr/stdout
// captured to a log file the test can read (and grep for secrets), stopped with a signal of the
// test's choice. Used by the lifecycle, fault, TLS and load tests — never a mock. ConnectTo
// gives a client connection to it.
//
//   testing::ChildServer server({"--db", db});
//   ASSERT_TRUE(server.Start()) << server.log();
//   ... connect to server.address() ...
//   server.Signal(SIGKILL);
//   int status = server.Wait(std::chrono::seconds(10));
//
// Options: `fsize_limit_bytes` > 0 starts the child with RLIMIT_FSIZE's soft limit at that size
// (SIGXFSZ ignored, so a write past it fails with EFBIG as a full disk would fail with ENOSPC);
// RaiseFileSizeLimit() lifts it again in the running child ("space returns").
#ifndef FMPC_TESTS_SERVER_CHILD_SERVER_H_
#define FMPC_TESTS_SERVER_CHILD_SERVER_H_

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "client/connection.h"

namespace fmpc::testing {

inline std::string ServerBinary() { return std::string(FMPC_BINARY_DIR) + "/server/fmpc-server"; }

inline std::string ReadWholeFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

class ChildServer {
 public:
  // `args` follow the binary name; "--listen 127.0.0.1:0" is added unless args name --listen or
  // --config; "--log-level info" unless they name --log-level. `log_path` receives stdout+stderr.
  ChildServer(std::vector<std::string> args, std::string log_path, long long fsize_limit_bytes = 0)
      : args_(std::move(args)), log_path_(std::move(log_path)), fsize_limit_(fsize_limit_bytes) {}
  ~ChildServer() {
    if (running()) {
      Signal(SIGKILL);
      Wait(std::chrono::seconds(10));
    }
  }
  ChildServer(const ChildServer&) = delete;
  ChildServer& operator=(const ChildServer&) = delete;

  // Forks and execs; true once the child logged "event=serving port=N" (within `timeout`),
  // false if it exited first or took longer (then exit_status() / log() say why).
  bool Start(std::chrono::milliseconds timeout = std::chrono::milliseconds(30000)) {
    port_ = 0;
    exit_status_ = -1;
    log_offset_ = ReadWholeFile(log_path_).size();
    std::vector<std::string> argv = {binary_};
    bool has_listen = false;
    bool has_level = false;
    for (const std::string& a : args_) {
      has_listen = has_listen || a == "--listen" || a == "--config";
      has_level = has_level || a == "--log-level";
    }
    argv.insert(argv.end(), args_.begin(), args_.end());
    if (!has_listen) argv.insert(argv.end(), {"--listen", "127.0.0.1:0"});
    if (!has_level) argv.insert(argv.end(), {"--log-level", "info"});
    std::vector<char*> raw;
    for (std::string& a : argv) raw.push_back(a.data());
    raw.push_back(nullptr);

    pid_ = fork();
    if (pid_ == 0) {
      const int fd = ::open(log_path_.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0600);
      if (fd >= 0) {
        dup2(fd, STDERR_FILENO);
        dup2(fd, STDOUT_FILENO);
      }
      if (fsize_limit_ > 0) {
        signal(SIGXFSZ, SIG_IGN);  // survives exec: a write past the limit fails with EFBIG
        rlimit limit{};
        getrlimit(RLIMIT_FSIZE, &limit);
        limit.rlim_cur = static_cast<rlim_t>(fsize_limit_);
        setrlimit(RLIMIT_FSIZE, &limit);
      }
      if (run_as_nobody_ && (setgid(65534) != 0 || setuid(65534) != 0)) _exit(126);
      for (const auto& [key, value] : environment_) setenv(key.c_str(), value.c_str(), 1);
      execv(raw[0], raw.data());
      _exit(127);
    }
    const auto give_up = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < give_up) {
      const std::string text = log();
      const char* key = "event=serving port=";
      const std::size_t at = text.find(key);
      if (at != std::string::npos) {
        port_ = std::atoi(text.c_str() + at + std::strlen(key));
        if (port_ > 0) return true;
      }
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exit_status_ = status;
        pid_ = -1;
        return false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }

  bool Signal(int signal_number) const { return pid_ > 0 && kill(pid_, signal_number) == 0; }

  // Waits for the child to end; returns the waitpid status, or -1 after `timeout` (the child is
  // then killed with SIGKILL and reaped, so no process outlives the test).
  int Wait(std::chrono::milliseconds timeout) {
    if (pid_ <= 0) return exit_status_;
    const auto give_up = std::chrono::steady_clock::now() + timeout;
    for (;;) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        exit_status_ = status;
        pid_ = -1;
        return status;
      }
      if (std::chrono::steady_clock::now() >= give_up) {
        kill(pid_, SIGKILL);
        waitpid(pid_, &status, 0);
        pid_ = -1;
        exit_status_ = -1;
        return -1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }

  // Lifts RLIMIT_FSIZE of the running child to its hard limit.
  bool RaiseFileSizeLimit() const {
    rlimit limit{};
    if (prlimit(pid_, RLIMIT_FSIZE, nullptr, &limit) != 0) return false;
    limit.rlim_cur = limit.rlim_max;
    return prlimit(pid_, RLIMIT_FSIZE, &limit, nullptr) == 0;
  }

  // Another server binary built from the same sources (e.g. FaultVfsServerBinary()).
  void set_binary(std::string path) { binary_ = std::move(path); }
  // An environment variable set in the child before exec.
  void set_environment(std::string key, std::string value) {
    environment_.emplace_back(std::move(key), std::move(value));
  }

  // Drop root in the child before exec (root ignores file modes); uid/gid 65534.
  void set_run_as_nobody(bool on) { run_as_nobody_ = on; }

  bool running() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }
  int port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  int exit_status() const { return exit_status_; }
  // Everything this child (this Start) wrote so far.
  std::string log() const { return ReadWholeFile(log_path_).substr(log_offset_); }
  // Everything every start wrote to the log file.
  std::string full_log() const { return ReadWholeFile(log_path_); }

 private:
  std::vector<std::string> args_;
  std::string binary_ = ServerBinary();
  std::vector<std::pair<std::string, std::string>> environment_;
  std::string log_path_;
  long long fsize_limit_ = 0;
  bool run_as_nobody_ = false;
  pid_t pid_ = -1;
  int port_ = 0;
  int exit_status_ = -1;
  std::size_t log_offset_ = 0;
};

// "exited 0", "killed by signal 9", "timed out" — for assertion messages.
inline std::string DescribeWaitStatus(int status) {
  if (status == -1) return "did not exit in time";
  if (WIFEXITED(status)) return "exited " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return "killed by signal " + std::to_string(WTERMSIG(status));
  return "status " + std::to_string(status);
}

// A client connection to `server` whose calls time out after `timeout`; nullptr, with a test
// failure, when it cannot be made.
inline std::unique_ptr<Connection> ConnectTo(
    const ChildServer& server,
    std::chrono::milliseconds timeout = ClientOptions{}.default_timeout) {
  ClientOptions options;
  options.server = server.address();
  options.default_timeout = timeout;
  absl::StatusOr<std::unique_ptr<Connection>> c = Connection::Connect(options);
  EXPECT_TRUE(c.ok()) << c.status();
  return c.ok() ? *std::move(c) : nullptr;
}

}  // namespace fmpc::testing

#endif  // FMPC_TESTS_SERVER_CHILD_SERVER_H_
