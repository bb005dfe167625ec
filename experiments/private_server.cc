#include "experiments/private_server.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"

namespace fmpc {
namespace {

std::string ReadFile(const std::string& path) {
  std::ifstream in(path);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

std::string SelfDirectory() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string() : self.parent_path().string();
}

bool IsExecutable(const std::string& path) {
  return !path.empty() && ::access(path.c_str(), X_OK) == 0 && !std::filesystem::is_directory(path);
}

}  // namespace

absl::StatusOr<std::string> FindServerBinary(const std::string& explicit_path) {
  std::vector<std::string> tried;
  if (!explicit_path.empty()) {
    if (IsExecutable(explicit_path)) return explicit_path;
    return absl::NotFoundError(
        absl::StrCat("--server-binary: ", explicit_path, " is not an executable file"));
  }
  if (const char* env = std::getenv("FMPC_SERVER_BINARY"); env != nullptr && *env != '\0') {
    if (IsExecutable(env)) return std::string(env);
    tried.push_back(absl::StrCat("$FMPC_SERVER_BINARY=", env));
  }
  const std::string self = SelfDirectory();
  if (!self.empty()) {
    for (const std::string& p : {self + "/fmpc-server", self + "/../server/fmpc-server"}) {
      if (IsExecutable(p)) return p;
      tried.push_back(p);
    }
  }
#ifdef FMPC_DEFAULT_SERVER_BINARY
  if (IsExecutable(FMPC_DEFAULT_SERVER_BINARY)) return std::string(FMPC_DEFAULT_SERVER_BINARY);
  tried.push_back(FMPC_DEFAULT_SERVER_BINARY);
#endif
  std::string list;
  for (const std::string& t : tried) absl::StrAppend(&list, list.empty() ? "" : ", ", t);
  return absl::NotFoundError(
      absl::StrCat("fmpc-server: not found (tried ", list, "); pass --server-binary or --server"));
}

PrivateServer::~PrivateServer() { (void)Stop(); }

absl::Status PrivateServer::Start(const std::string& binary) {
  char pattern[] = "/tmp/fmpc-experiment-XXXXXX";
  if (::mkdtemp(pattern) == nullptr) {
    return absl::InternalError(absl::StrCat("mkdtemp: ", std::strerror(errno)));
  }
  dir_ = pattern;
  const std::string log = dir_ + "/server.log";
  std::vector<std::string> args = {
      binary, "--db", dir_ + "/fmpc.db", "--listen", "127.0.0.1:0", "--log-level", "info"};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_ = ::fork();
  if (pid_ < 0) return absl::InternalError(absl::StrCat("fork: ", std::strerror(errno)));
  if (pid_ == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0600);
    if (fd >= 0) {
      ::dup2(fd, STDERR_FILENO);
      ::dup2(fd, STDOUT_FILENO);
    }
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (std::chrono::steady_clock::now() < give_up) {
    const std::string text = ReadFile(log);
    const char* key = "event=serving port=";
    if (const size_t at = text.find(key); at != std::string::npos) {
      port_ = std::atoi(text.c_str() + at + std::strlen(key));
      if (port_ > 0) return absl::OkStatus();
    }
    int status = 0;
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return absl::UnavailableError(absl::StrCat(
          "fmpc-server (", binary,
          ") exited at start: ", text.substr(text.size() > 2000 ? text.size() - 2000 : 0)));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  (void)Stop();
  return absl::UnavailableError("fmpc-server: no \"event=serving\" within 30 s");
}

absl::Status PrivateServer::Stop() {
  if (pid_ > 0) {
    ::kill(pid_, SIGTERM);
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    int status = 0;
    while (::waitpid(pid_, &status, WNOHANG) != pid_) {
      if (std::chrono::steady_clock::now() > give_up) {
        ::kill(pid_, SIGKILL);
        ::waitpid(pid_, &status, 0);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    pid_ = -1;
  }
  if (!dir_.empty()) {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
    dir_.clear();
  }
  return absl::OkStatus();
}

std::string PrivateServer::address() const { return absl::StrCat("127.0.0.1:", port_); }

}  // namespace fmpc
