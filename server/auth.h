// Bearer-token authentication and role checks, done in each handler from the call metadata
// ("authorization: Bearer TOKEN"). gRPC's AuthMetadataProcessor only runs on TLS channels, and
// the loopback development setup has none, so the check lives here and every handler calls
// Authenticator::Check exactly once, first.
//
// Roles (docs/API.md has the table per RPC):
//   historian: Historian.Ingest / Query / ListTags
//   operator:  Control.Predict / OptimizeMove and the read-only Models calls
//   admin:     everything
//
// Tokens are compared in constant time (no early exit on the first differing byte, all
// configured tokens are always scanned) and never logged: only the token's name is.
// Thread-safety: an Authenticator is immutable after construction; Check is thread-safe.
#ifndef FMPC_SERVER_AUTH_H_
#define FMPC_SERVER_AUTH_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace fmpc {

enum class Role { kHistorian, kOperator, kAdmin };

// "historian", "operator", "admin".
absl::string_view RoleName(Role role);
absl::StatusOr<Role> ParseRole(absl::string_view name);

// What an RPC needs. Admin tokens pass every check.
enum class Access {
  kHistorian,  // historian or admin
  kOperator,   // operator or admin
  kModelRead,  // operator or admin (read-only model and rule-set calls)
  kAdmin,      // admin only
};

struct TokenEntry {
  std::string name;   // for logs: which client this is
  std::string token;  // the secret
  Role role = Role::kAdmin;
};

// Who the caller is, after a successful check.
struct Principal {
  std::string name;  // token name, or "anonymous" when authentication is off
  Role role = Role::kAdmin;
};

// Byte-wise comparison whose running time depends only on the lengths, not on where the
// strings differ.
bool ConstantTimeEquals(absl::string_view a, absl::string_view b);

class Authenticator {
 public:
  // Empty `tokens` turns authentication off: every caller is an anonymous admin. The server
  // allows that only on loopback or with --insecure (server/listen_policy.h).
  explicit Authenticator(std::vector<TokenEntry> tokens);

  bool enabled() const { return !tokens_.empty(); }

  // `authorization_header` is the raw metadata value (empty when absent).
  // UNAUTHENTICATED: missing header, not "Bearer <token>", unknown token.
  // PERMISSION_DENIED: the token's role does not grant `access`; the message names the role
  // needed and the role held, never the token.
  absl::StatusOr<Principal> Check(absl::string_view authorization_header, Access access,
                                  absl::string_view rpc_name) const;

 private:
  std::vector<TokenEntry> tokens_;
};

// True when `role` grants `access`.
bool RoleGrants(Role role, Access access);

}  // namespace fmpc

#endif  // FMPC_SERVER_AUTH_H_
