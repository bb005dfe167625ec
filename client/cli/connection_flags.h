// The command-line flags of a connection to fmpc-server, for every program that connects with
// ClientOptions (the fmpc CLI, fmpc-bench): one spelling and one help text for each. An empty
// flag falls back on its environment variable (ClientOptions::ApplyEnvironment).
#ifndef FMPC_CLIENT_CLI_CONNECTION_FLAGS_H_
#define FMPC_CLIENT_CLI_CONNECTION_FLAGS_H_

#include <CLI/CLI.hpp>

#include "client/connection.h"

namespace fmpc::cli {

// --server, --token, --ca-cert and --tls into `client`.
inline void AddConnectionFlags(CLI::App& app, ClientOptions& client) {
  app.add_option("--server", client.server, "host:port ($FMPC_SERVER, default 127.0.0.1:50051)");
  app.add_option("--token", client.token, "bearer token ($FMPC_TOKEN)");
  app.add_option("--ca-cert", client.ca_cert_path,
                 "PEM CA of the server ($FMPC_CA_CERT); turns TLS on");
  app.add_flag("--tls", client.tls, "TLS with the system roots");
}

}  // namespace fmpc::cli

#endif  // FMPC_CLIENT_CLI_CONNECTION_FLAGS_H_
