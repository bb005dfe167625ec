#include "client/connection.h"

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"

namespace fmpc {
namespace {

std::string Env(const char* name) {
  const char* value = std::getenv(name);
  return value == nullptr ? std::string() : std::string(value);
}

// Loopback check for the token-over-plaintext guard; mirrors the server's listen policy for
// the spellings people use (the client must not depend on server/).
bool LooksLoopback(const std::string& target) {
  std::string host = target;
  if (absl::StartsWith(host, "dns:///")) host = host.substr(7);
  if (absl::StartsWith(host, "ipv4:")) host = host.substr(5);
  if (absl::StartsWith(host, "ipv6:")) host = host.substr(5);
  if (absl::StartsWith(host, "unix:")) return true;
  if (absl::StartsWith(host, "[")) {
    host = host.substr(1, host.find(']') - 1);
  } else if (host.find(':') != std::string::npos) {
    host = host.substr(0, host.rfind(':'));
  }
  host = absl::AsciiStrToLower(host);
  return host == "localhost" || absl::StartsWith(host, "127.") || host == "::1";
}

}  // namespace

void ClientOptions::ApplyEnvironment() {
  if (server.empty()) server = Env("FMPC_SERVER");
  if (server.empty()) server = "127.0.0.1:50051";
  if (token.empty()) token = Env("FMPC_TOKEN");
  if (ca_cert_path.empty()) ca_cert_path = Env("FMPC_CA_CERT");
}

absl::Status FromGrpcStatus(const grpc::Status& status) {
  if (status.ok()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(status.error_code()), status.error_message());
}

absl::StatusOr<std::unique_ptr<Connection>> Connection::Connect(ClientOptions options) {
  if (options.server.empty()) options.server = "127.0.0.1:50051";
  const bool tls = options.tls || !options.ca_cert_path.empty();
  std::shared_ptr<grpc::ChannelCredentials> credentials;
  if (tls) {
    grpc::SslCredentialsOptions ssl;
    if (!options.ca_cert_path.empty()) {
      std::ifstream in(options.ca_cert_path);
      if (!in) {
        return absl::InvalidArgumentError(
            absl::StrCat("--ca-cert: cannot read '", options.ca_cert_path, "'"));
      }
      std::stringstream pem;
      pem << in.rdbuf();
      ssl.pem_root_certs = pem.str();
    }
    credentials = grpc::SslCredentials(ssl);
  } else {
    if (!options.token.empty() && !options.allow_insecure && !LooksLoopback(options.server)) {
      return absl::InvalidArgumentError(
          absl::StrCat("--server: refusing to send a token in plaintext to '", options.server,
                       "'; use --ca-cert/--tls or --insecure"));
    }
    credentials = grpc::InsecureChannelCredentials();
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(options.max_message_bytes);
  args.SetMaxSendMessageSize(options.max_message_bytes);
  if (!options.tls_server_name.empty()) {
    args.SetSslTargetNameOverride(options.tls_server_name);
  }
  std::shared_ptr<grpc::Channel> channel =
      grpc::CreateCustomChannel(options.server, credentials, args);
  return std::unique_ptr<Connection>(new Connection(std::move(options), std::move(channel)));
}

Connection::Connection(ClientOptions options, std::shared_ptr<grpc::Channel> channel)
    : options_(std::move(options)),
      channel_(std::move(channel)),
      historian_(fmpc::v1::Historian::NewStub(channel_)),
      models_(fmpc::v1::Models::NewStub(channel_)),
      control_(fmpc::v1::Control::NewStub(channel_)),
      health_(grpc::health::v1::Health::NewStub(channel_)) {}

std::unique_ptr<grpc::ClientContext> Connection::NewContext(
    std::chrono::milliseconds timeout) const {
  auto context = std::make_unique<grpc::ClientContext>();
  if (!options_.token.empty()) {
    context->AddMetadata("authorization", absl::StrCat("Bearer ", options_.token));
  }
  const std::chrono::milliseconds t = timeout.count() > 0 ? timeout : options_.default_timeout;
  context->set_deadline(std::chrono::system_clock::now() + t);
  return context;
}

}  // namespace fmpc
