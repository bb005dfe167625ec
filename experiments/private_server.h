// PrivateServer: an fmpc-server child process on a temporary SQLite file and a free loopback
// port, for `fmpc-plant experiment` when no --server is given. Started with `--listen
// 127.0.0.1:0` (the kernel picks the port; the server logs "event=serving port=N", which is how
// the port is learnt), no tokens (auth off, loopback only), stopped with SIGTERM (SIGKILL after
// 10 s) and its directory removed by Stop() or the destructor.
//
// Binary lookup (FindServerBinary): the explicit path, else $FMPC_SERVER_BINARY, else
// `fmpc-server` next to the running executable, else ../server/fmpc-server relative to it (the
// build tree), else the build-time path FMPC_DEFAULT_SERVER_BINARY.
//
// Thread-safety: none; one owner.
#ifndef FMPC_PLANTS_EXPERIMENTS_PRIVATE_SERVER_H_
#define FMPC_PLANTS_EXPERIMENTS_PRIVATE_SERVER_H_

#include <sys/types.h>

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace fmpc {

// NOT_FOUND listing the places tried when no executable is found.
absl::StatusOr<std::string> FindServerBinary(const std::string& explicit_path);

class PrivateServer {
 public:
  PrivateServer() = default;
  ~PrivateServer();
  PrivateServer(const PrivateServer&) = delete;
  PrivateServer& operator=(const PrivateServer&) = delete;

  // Errors: INTERNAL (cannot create the directory or fork), UNAVAILABLE (the child exited or
  // did not report its port within 30 s; the message carries the end of its log).
  absl::Status Start(const std::string& binary);
  // SIGTERM, wait, remove the directory. OK also when not running.
  absl::Status Stop();

  std::string address() const;        // "127.0.0.1:PORT"
  pid_t pid() const { return pid_; }  // −1 when not running
  const std::string& directory() const { return dir_; }

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  std::string dir_;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_EXPERIMENTS_PRIVATE_SERVER_H_
