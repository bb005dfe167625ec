// The plumbing every `fmpc` command shares: the global options, the connection, the one way a
// unary call is made and answered (a table for people, proto3 JSON with --json), and the parsers
// of the flags several commands take. Each command group lives in its own file
// (client/cli/commands.h); client/fmpc_main.cc wires them.
//
// Exit codes (main): 0, 1 with "fmpc: CODE: message" on stderr for an error, 2 for a bad
// command line.
#ifndef FMPC_CLIENT_CLI_CLI_H_
#define FMPC_CLIENT_CLI_CLI_H_

#include <google/protobuf/message.h>
#include <grpcpp/client_context.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "client/connection.h"
#include "client/csv_samples.h"
#include "fmpc/v1/common.pb.h"

namespace fmpc::cli {

struct Globals {
  ClientOptions client;
  bool json = false;
  int timeout_s = 30;
};

void PrintJson(const google::protobuf::Message& message);
std::string Num(double v);        // %.6g
std::string Time(int64_t us);     // RFC 3339, "-" for 0
int Fail(const absl::Status& s);  // prints it, returns 1

class Cli {
 public:
  explicit Cli(const Globals* globals) : globals_(globals) {}

  const Connection& c() const { return *connection_; }
  bool json() const { return globals_->json; }
  const absl::Status& result() const { return result_; }

  // `body` as a CLI11 callback: connect, run, keep the status for main's exit code.
  std::function<void()> Run(std::function<absl::Status()> body);

  // One unary call on a fresh context; the answer as JSON (--json) or through `human`.
  template <typename Stub, typename Request, typename Response, typename Human>
  absl::Status Unary(Stub& stub,
                     grpc::Status (Stub::*method)(grpc::ClientContext*, const Request&, Response*),
                     const Request& request, Human&& human) const {
    Response response;
    const grpc::Status status = CallUnary(c(), stub, method, request, &response);
    return Answer(status, response, std::forward<Human>(human));
  }

  // A finished call's status and answer, printed as Unary does.
  template <typename Response, typename Human>
  absl::Status Answer(const grpc::Status& status, const Response& response, Human&& human) const {
    if (!status.ok()) return FromGrpcStatus(status);
    if (json()) {
      PrintJson(response);
    } else {
      human(response);
    }
    return absl::OkStatus();
  }

 private:
  absl::Status Connect();

  const Globals* globals_;
  std::unique_ptr<Connection> connection_;
  absl::Status result_;
};

// "TAG=V[,V...]" → (tag, values); `flag` names the flag in errors.
absl::StatusOr<std::pair<std::string, std::vector<double>>> ParseTagValues(const std::string& text,
                                                                           const char* flag);
// A columns file (client/csv_samples.h, ReadCsvColumns); `flag` names it in errors.
absl::StatusOr<CsvColumns> ReadColumnsFile(const std::string& path, const char* flag);
void AddTagValues(const CsvColumns& columns,
                  google::protobuf::RepeatedPtrField<fmpc::v1::TagValues>* out);
absl::StatusOr<fmpc::v1::Window> WindowFromFile(const std::string& path);

}  // namespace fmpc::cli

#endif  // FMPC_CLIENT_CLI_CLI_H_
