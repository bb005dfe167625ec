#include "server/listen_policy.h"

#include <arpa/inet.h>
#include <netinet/in.h>

#include <array>
#include <cstdint>
#include <cstring>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"

namespace fmpc {

absl::StatusOr<ListenAddress> ParseListenAddress(absl::string_view address,
                                                 absl::string_view field) {
  ListenAddress out;
  if (absl::StartsWith(address, "unix:") || absl::StartsWith(address, "unix-abstract:")) {
    out.is_unix = true;
    out.host = std::string(address.substr(address.find(':') + 1));
    if (out.host.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(field, ": unix socket path is empty"));
    }
    return out;
  }
  absl::string_view host;
  absl::string_view port;
  if (absl::StartsWith(address, "[")) {
    const std::size_t close = address.find(']');
    if (close == absl::string_view::npos || close + 1 >= address.size() ||
        address[close + 1] != ':') {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ": expected '[v6-address]:port', got '", address, "'"));
    }
    host = address.substr(1, close - 1);
    port = address.substr(close + 2);
  } else {
    const std::size_t colon = address.rfind(':');
    if (colon == absl::string_view::npos ||
        address.find(':') != colon /* bare v6 without brackets */) {
      return absl::InvalidArgumentError(absl::StrCat(
          field, ": expected 'host:port' or '[v6-address]:port', got '", address, "'"));
    }
    host = address.substr(0, colon);
    port = address.substr(colon + 1);
  }
  if (host.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(field, ": host is empty in '", address, "'"));
  }
  int port_number = -1;
  if (!absl::SimpleAtoi(port, &port_number) || port_number < 0 || port_number > 65535) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, ": port must be an integer in [0, 65535], got '", port, "'"));
  }
  out.host = std::string(host);
  out.port = port_number;
  return out;
}

bool IsLoopback(const ListenAddress& address) {
  if (address.is_unix) return true;
  if (absl::AsciiStrToLower(address.host) == "localhost") return true;
  in_addr v4{};
  if (inet_pton(AF_INET, address.host.c_str(), &v4) == 1) {
    return (ntohl(v4.s_addr) >> 24) == 127u;
  }
  in6_addr v6{};
  if (inet_pton(AF_INET6, address.host.c_str(), &v6) == 1) {
    std::array<std::uint8_t, 16> bytes{};
    std::memcpy(bytes.data(), &v6, bytes.size());
    bool ok = bytes[15] == 1;
    for (int i = 0; i < 15; ++i) ok = ok && bytes[static_cast<std::size_t>(i)] == 0;
    if (ok) return true;
    // IPv4-mapped loopback ::ffff:127.x.y.z.
    bool mapped = bytes[10] == 0xff && bytes[11] == 0xff && bytes[12] == 127;
    for (int i = 0; i < 10; ++i) mapped = mapped && bytes[static_cast<std::size_t>(i)] == 0;
    return mapped;
  }
  return false;
}

absl::Status CheckListenPolicy(absl::string_view address, bool tls_enabled, bool tokens_configured,
                               bool insecure) {
  absl::StatusOr<ListenAddress> parsed = ParseListenAddress(address);
  if (!parsed.ok()) return parsed.status();
  if (IsLoopback(*parsed) || insecure || (tls_enabled && tokens_configured)) {
    return absl::OkStatus();
  }
  std::string missing;
  if (!tls_enabled) missing = "TLS ([tls] cert and key)";
  if (!tokens_configured) {
    absl::StrAppend(&missing, missing.empty() ? "" : " and ", "bearer tokens ([[tokens]])");
  }
  return absl::FailedPreconditionError(
      absl::StrCat("listen: '", address, "' is reachable beyond loopback and needs ", missing,
                   "; configure them or pass --insecure"));
}

}  // namespace fmpc
