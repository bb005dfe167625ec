#include "server/http_endpoint.h"

#include <civetweb.h>

#include <cstring>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "server/listen_policy.h"

namespace fmpc {

absl::StatusOr<std::unique_ptr<HttpEndpoint>> HttpEndpoint::Start(const std::string& listen,
                                                                  MetricsText metrics_text) {
  FMPC_ASSIGN_OR_RETURN(const ListenAddress address, ParseListenAddress(listen, "http_listen"));
  if (address.is_unix) {
    return absl::InvalidArgumentError("http_listen: must be host:port, not a unix socket");
  }
  const std::string host = address.host.find(':') != std::string::npos
                               ? absl::StrCat("[", address.host, "]")
                               : address.host;
  const std::string ports = absl::StrCat(host, ":", address.port);
  // Two threads: a scrape every few seconds and a page view are all this port serves.
  const char* options[] = {"listening_ports",    ports.c_str(), "num_threads", "2",
                           "request_timeout_ms", "10000",       nullptr};
  mg_callbacks callbacks;
  std::memset(&callbacks, 0, sizeof(callbacks));
  mg_context* context = mg_start(&callbacks, nullptr, options);
  if (context == nullptr) {
    return absl::UnavailableError(absl::StrCat("http_listen: cannot listen on '", listen, "'"));
  }
  mg_server_port bound[2];
  const int n = mg_get_server_ports(context, 2, bound);
  std::unique_ptr<HttpEndpoint> endpoint(
      new HttpEndpoint(context, std::move(metrics_text), n > 0 ? bound[0].port : 0));
  mg_set_request_handler(context, "/metrics$", &HttpEndpoint::ServeMetrics, endpoint.get());
  return endpoint;
}

HttpEndpoint::~HttpEndpoint() { mg_stop(context_); }

int HttpEndpoint::ServeMetrics(mg_connection* connection, void* self) {
  const mg_request_info* request = mg_get_request_info(connection);
  const bool head = std::strcmp(request->request_method, "HEAD") == 0;
  if (!head && std::strcmp(request->request_method, "GET") != 0) {
    mg_printf(connection,
              "HTTP/1.1 405 Method Not Allowed\r\nAllow: GET, HEAD\r\nContent-Length: 0\r\n"
              "Connection: close\r\n\r\n");
    return 405;
  }
  const std::string body = static_cast<HttpEndpoint*>(self)->metrics_text_();
  mg_printf(connection,
            "HTTP/1.1 200 OK\r\nContent-Type: text/plain; version=0.0.4; charset=utf-8\r\n"
            "Content-Length: %zu\r\nConnection: close\r\n\r\n",
            body.size());
  if (!head) mg_write(connection, body.data(), body.size());
  return 200;
}

}  // namespace fmpc
