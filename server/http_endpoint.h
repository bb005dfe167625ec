// The HTTP side of fmpc-server (civetweb): a table of routes, each an exact path and a handler —
// GET /metrics (server/metrics.h) and the operator page with its JSON gateway
// (server/operator_page.h). Off unless ServerConfig.http_listen is set; the listener obeys the
// gRPC listener's rule (server/listen_policy.h) with no TLS: loopback, or --insecure.
//
// Thread-safety: civetweb calls the handlers on its own threads; they must be safe to call from
// any thread. Start and the destructor run on one thread.
#ifndef FMPC_SERVER_HTTP_ENDPOINT_H_
#define FMPC_SERVER_HTTP_ENDPOINT_H_

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

struct mg_context;
struct mg_connection;

namespace fmpc {

struct HttpRequest {
  std::string method;         // "GET", "HEAD", "POST"
  std::string body;           // at most HttpEndpoint::kMaxBodyBytes
  std::string authorization;  // the Authorization header, "" when absent
};

struct HttpAnswer {
  int code = 200;
  std::string content_type = "text/plain; charset=utf-8";
  std::string body;
};

struct HttpRoute {
  std::string path;                  // exact, e.g. "/metrics"
  std::vector<std::string> methods;  // others are answered 405; HEAD is served as GET
  std::function<HttpAnswer(const HttpRequest&)> handle;
};

class HttpEndpoint {
 public:
  static constexpr size_t kMaxBodyBytes = 64 * 1024;  // larger requests: 413

  // Listens on `listen` ("127.0.0.1:9464"; port 0 = the kernel picks). INVALID_ARGUMENT naming
  // http_listen for a bad address, UNAVAILABLE when it cannot bind.
  static absl::StatusOr<std::unique_ptr<HttpEndpoint>> Start(const std::string& listen,
                                                             std::vector<HttpRoute> routes);
  ~HttpEndpoint();  // stops serving; in-flight requests finish first
  HttpEndpoint(const HttpEndpoint&) = delete;
  HttpEndpoint& operator=(const HttpEndpoint&) = delete;

  int port() const { return port_; }

 private:
  HttpEndpoint(mg_context* context, std::vector<HttpRoute> routes, int port)
      : context_(context), routes_(std::move(routes)), port_(port) {}
  static int Serve(mg_connection* connection, void* route);

  mg_context* context_;
  std::vector<HttpRoute> routes_;  // civetweb holds pointers to its elements: never resized
  int port_;
};

}  // namespace fmpc

#endif  // FMPC_SERVER_HTTP_ENDPOINT_H_
