#include "server/auth.h"

#include <algorithm>
#include <cstddef>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace fmpc {

absl::string_view RoleName(Role role) {
  switch (role) {
    case Role::kHistorian:
      return "historian";
    case Role::kOperator:
      return "operator";
    case Role::kAdmin:
      return "admin";
  }
  return "unknown";
}

absl::StatusOr<Role> ParseRole(absl::string_view name) {
  if (name == "historian") return Role::kHistorian;
  if (name == "operator") return Role::kOperator;
  if (name == "admin") return Role::kAdmin;
  return absl::InvalidArgumentError(
      absl::StrCat("role: must be one of historian, operator, admin, got '", name, "'"));
}

bool RoleGrants(Role role, Access access) {
  if (role == Role::kAdmin) return true;
  switch (access) {
    case Access::kHistorian:
      return role == Role::kHistorian;
    case Access::kOperator:
    case Access::kModelRead:
      return role == Role::kOperator;
    case Access::kAdmin:
      return false;
  }
  return false;
}

namespace {

absl::string_view AccessName(Access access) {
  switch (access) {
    case Access::kHistorian:
      return "historian";
    case Access::kOperator:
    case Access::kModelRead:
      return "operator";
    case Access::kAdmin:
      return "admin";
  }
  return "admin";
}

}  // namespace

bool ConstantTimeEquals(absl::string_view a, absl::string_view b) {
  // Walk the longer length so the loop count does not depend on the contents; fold in the
  // length difference so a prefix never matches.
  const std::size_t n = std::max(a.size(), b.size());
  unsigned diff = a.size() == b.size() ? 0u : 1u;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned ca = i < a.size() ? static_cast<unsigned char>(a[i]) : 0u;
    const unsigned cb = i < b.size() ? static_cast<unsigned char>(b[i]) : 0u;
    diff |= ca ^ cb;
  }
  return diff == 0;
}

Authenticator::Authenticator(std::vector<TokenEntry> tokens) : tokens_(std::move(tokens)) {}

absl::StatusOr<Principal> Authenticator::Check(absl::string_view authorization_header,
                                               Access access, absl::string_view rpc_name) const {
  if (!enabled()) return Principal{"anonymous", Role::kAdmin};
  if (authorization_header.empty()) {
    return absl::UnauthenticatedError(
        absl::StrCat("authorization: missing bearer token for ", rpc_name));
  }
  constexpr absl::string_view kScheme = "bearer ";
  if (authorization_header.size() <= kScheme.size() ||
      !absl::StartsWithIgnoreCase(authorization_header, kScheme)) {
    return absl::UnauthenticatedError("authorization: must be 'Bearer <token>'");
  }
  const absl::string_view presented =
      absl::StripAsciiWhitespace(authorization_header.substr(kScheme.size()));
  // Scan every token, without breaking early, so timing does not reveal which one matched.
  const TokenEntry* match = nullptr;
  for (const TokenEntry& entry : tokens_) {
    if (ConstantTimeEquals(presented, entry.token) && match == nullptr) match = &entry;
  }
  if (match == nullptr) {
    return absl::UnauthenticatedError("authorization: unknown bearer token");
  }
  if (!RoleGrants(match->role, access)) {
    return absl::PermissionDeniedError(
        absl::StrCat("authorization: ", rpc_name, " needs role ", AccessName(access),
                     " or admin; token '", match->name, "' has role ", RoleName(match->role)));
  }
  return Principal{match->name, match->role};
}

}  // namespace fmpc
