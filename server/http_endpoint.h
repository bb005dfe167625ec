// The HTTP side of fmpc-server (civetweb): GET /metrics, the Prometheus text exposition of
// server/metrics.h. Off unless ServerConfig.http_listen is set; the listener obeys the gRPC
// listener's rule (server/listen_policy.h) with no TLS: loopback, or --insecure.
//
// Thread-safety: civetweb calls the handler on its own threads; `metrics_text` must be safe to
// call from any thread. Start and the destructor run on one thread.
#ifndef FMPC_SERVER_HTTP_ENDPOINT_H_
#define FMPC_SERVER_HTTP_ENDPOINT_H_

#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"

struct mg_context;
struct mg_connection;

namespace fmpc {

class HttpEndpoint {
 public:
  using MetricsText = std::function<std::string()>;

  // Listens on `listen` ("127.0.0.1:9464"; port 0 = the kernel picks). INVALID_ARGUMENT naming
  // http_listen for a bad address, UNAVAILABLE when it cannot bind.
  static absl::StatusOr<std::unique_ptr<HttpEndpoint>> Start(const std::string& listen,
                                                             MetricsText metrics_text);
  ~HttpEndpoint();  // stops serving; in-flight requests finish first
  HttpEndpoint(const HttpEndpoint&) = delete;
  HttpEndpoint& operator=(const HttpEndpoint&) = delete;

  int port() const { return port_; }

 private:
  HttpEndpoint(mg_context* context, MetricsText metrics_text, int port)
      : context_(context), metrics_text_(std::move(metrics_text)), port_(port) {}
  static int ServeMetrics(mg_connection* connection, void* self);

  mg_context* context_;
  MetricsText metrics_text_;
  int port_;
};

}  // namespace fmpc

#endif  // FMPC_SERVER_HTTP_ENDPOINT_H_
