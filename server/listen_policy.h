// Where the server may listen. Policy (docs/DESIGN.md §8): a listener reachable from beyond this
// host needs TLS *and* bearer tokens, unless the operator says --insecure.
//
// Loopback means: an IPv4 address in 127.0.0.0/8, the IPv6 address ::1 (any spelling, with or
// without brackets), the name "localhost" (not resolved: a name is trusted only if it is that
// one), or a unix-domain socket ("unix:/path", "unix-abstract:name"). Everything else — 0.0.0.0,
// [::], a LAN address, any other host name — is treated as reachable from outside.
#ifndef FMPC_SERVER_LISTEN_POLICY_H_
#define FMPC_SERVER_LISTEN_POLICY_H_

#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace fmpc {

struct ListenAddress {
  std::string host;  // without brackets; the socket path for unix listeners
  int port = 0;      // 0 = let the kernel pick (tests); unused for unix sockets
  bool is_unix = false;
};

// Parses "host:port", "[v6]:port" or "unix:/path". Errors name `field` (e.g. "listen").
absl::StatusOr<ListenAddress> ParseListenAddress(absl::string_view address,
                                                 absl::string_view field = "listen");

bool IsLoopback(const ListenAddress& address);

// OK when the listener is loopback, or has TLS and tokens, or `insecure` is set.
// FAILED_PRECONDITION otherwise, saying what is missing.
absl::Status CheckListenPolicy(absl::string_view address, bool tls_enabled, bool tokens_configured,
                               bool insecure);

}  // namespace fmpc

#endif  // FMPC_SERVER_LISTEN_POLICY_H_
