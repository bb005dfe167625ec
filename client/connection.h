// Connection: a channel to fmpc-server plus the bearer token, and the stubs of every fmpc.v1
// service. Start here when writing a client (plants/ and the `fmpc` CLI both use it).
//
// Options come from flags first, then the environment:
//   FMPC_SERVER   host:port (default 127.0.0.1:50051)
//   FMPC_TOKEN    bearer token (sent as "authorization: Bearer TOKEN" on every call)
//   FMPC_CA_CERT  PEM file of the CA that signed the server certificate; setting it turns TLS on
// A token is sent over plaintext only to a loopback address; elsewhere Connect() refuses unless
// TLS is on or `allow_insecure` is set (the token would cross the network in the clear).
//
// Thread-safety: a Connection is immutable after Connect(); stubs and NewContext() may be used
// from any thread (gRPC stubs are thread-safe).
#ifndef FMPC_CLIENT_CONNECTION_H_
#define FMPC_CLIENT_CONNECTION_H_

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "fmpc/v1/control.grpc.pb.h"
#include "fmpc/v1/historian.grpc.pb.h"
#include "fmpc/v1/models.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"

namespace fmpc {

struct ClientOptions {
  std::string server;           // host:port; empty = $FMPC_SERVER or 127.0.0.1:50051
  std::string token;            // empty = $FMPC_TOKEN (may stay empty: auth-off servers)
  std::string ca_cert_path;     // empty = $FMPC_CA_CERT; non-empty turns TLS on
  bool tls = false;             // TLS with the system roots when no CA file is given
  std::string tls_server_name;  // override of the name checked in the certificate (tests)
  bool allow_insecure = false;  // allow sending a token in plaintext beyond loopback
  // Deadline applied by NewContext() unless the caller passes one.
  std::chrono::milliseconds default_timeout{30000};
  int max_message_bytes = 64 * 1024 * 1024;  // receive limit on the client side

  // Fills empty fields from FMPC_SERVER, FMPC_TOKEN, FMPC_CA_CERT.
  void ApplyEnvironment();
};

// grpc::Status → absl::Status, the client's one conversion (codes are numerically equal).
absl::Status FromGrpcStatus(const grpc::Status& status);

class Connection {
 public:
  // Creates the channel (lazily connected: errors show on the first call). INVALID_ARGUMENT for
  // unreadable CA file or a token over plaintext beyond loopback.
  static absl::StatusOr<std::unique_ptr<Connection>> Connect(ClientOptions options);

  // A context carrying the token and a deadline of `timeout` (<= 0: the default timeout).
  std::unique_ptr<grpc::ClientContext> NewContext(
      std::chrono::milliseconds timeout = std::chrono::milliseconds(0)) const;

  fmpc::v1::Historian::Stub& historian() const { return *historian_; }
  fmpc::v1::Models::Stub& models() const { return *models_; }
  fmpc::v1::Control::Stub& control() const { return *control_; }
  grpc::health::v1::Health::Stub& health() const { return *health_; }
  const std::shared_ptr<grpc::Channel>& channel() const { return channel_; }
  const ClientOptions& options() const { return options_; }

 private:
  Connection(ClientOptions options, std::shared_ptr<grpc::Channel> channel);

  ClientOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<fmpc::v1::Historian::Stub> historian_;
  std::unique_ptr<fmpc::v1::Models::Stub> models_;
  std::unique_ptr<fmpc::v1::Control::Stub> control_;
  std::unique_ptr<grpc::health::v1::Health::Stub> health_;
};

// One unary call of `stub` on a fresh context of `c` (its token and default deadline), e.g.
//   CallUnary(c, c.control(), &fmpc::v1::Control::Stub::Predict, request, &response).
template <typename Stub, typename Request, typename Response>
grpc::Status CallUnary(const Connection& c, Stub& stub,
                       grpc::Status (Stub::*method)(grpc::ClientContext*, const Request&,
                                                    Response*),
                       const Request& request, Response* response) {
  const std::unique_ptr<grpc::ClientContext> context = c.NewContext();
  return (stub.*method)(context.get(), request, response);
}

}  // namespace fmpc

#endif  // FMPC_CLIENT_CONNECTION_H_
