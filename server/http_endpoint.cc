#include "server/http_endpoint.h"

#include <civetweb.h>

#include <algorithm>
#include <cstring>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/base/status_macros.h"
#include "server/listen_policy.h"

namespace fmpc {
namespace {

const char* Reason(int code) {
  switch (code) {
    case 200:
      return "OK";
    case 400:
      return "Bad Request";
    case 401:
      return "Unauthorized";
    case 403:
      return "Forbidden";
    case 404:
      return "Not Found";
    case 405:
      return "Method Not Allowed";
    case 413:
      return "Payload Too Large";
    case 429:
      return "Too Many Requests";
    case 503:
      return "Service Unavailable";
    default:
      return "Internal Server Error";
  }
}

void Send(mg_connection* connection, const HttpAnswer& a, bool head, const std::string& extra) {
  mg_printf(connection,
            "HTTP/1.1 %d %s\r\nContent-Type: %s\r\nContent-Length: %zu\r\n"
            "Cache-Control: no-store\r\nX-Content-Type-Options: nosniff\r\n%sConnection: close"
            "\r\n\r\n",
            a.code, Reason(a.code), a.content_type.c_str(), a.body.size(), extra.c_str());
  if (!head) mg_write(connection, a.body.data(), a.body.size());
}

}  // namespace

absl::StatusOr<std::unique_ptr<HttpEndpoint>> HttpEndpoint::Start(const std::string& listen,
                                                                  std::vector<HttpRoute> routes) {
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
      new HttpEndpoint(context, std::move(routes), n > 0 ? bound[0].port : 0));
  for (HttpRoute& route : endpoint->routes_) {
    mg_set_request_handler(context, absl::StrCat(route.path, "$").c_str(), &HttpEndpoint::Serve,
                           &route);
  }
  return endpoint;
}

HttpEndpoint::~HttpEndpoint() { mg_stop(context_); }

int HttpEndpoint::Serve(mg_connection* connection, void* route_pointer) {
  const HttpRoute& route = *static_cast<const HttpRoute*>(route_pointer);
  const mg_request_info* info = mg_get_request_info(connection);
  HttpRequest request;
  request.method = info->request_method;
  const bool head = request.method == "HEAD";
  const std::string as = head ? "GET" : request.method;
  if (std::find(route.methods.begin(), route.methods.end(), as) == route.methods.end()) {
    HttpAnswer a{405, "text/plain; charset=utf-8", "method not allowed\n"};
    std::vector<std::string> allow = route.methods;
    if (std::find(allow.begin(), allow.end(), "GET") != allow.end()) allow.push_back("HEAD");
    Send(connection, a, head, absl::StrCat("Allow: ", absl::StrJoin(allow, ", "), "\r\n"));
    return a.code;
  }
  char buffer[4096];
  int got = 0;
  while (info->content_length <= static_cast<long long>(kMaxBodyBytes) &&
         request.body.size() <= kMaxBodyBytes &&
         (got = mg_read(connection, buffer, sizeof(buffer))) > 0) {
    request.body.append(buffer, static_cast<size_t>(got));
  }
  if (info->content_length > static_cast<long long>(kMaxBodyBytes) ||
      request.body.size() > kMaxBodyBytes) {  // declared too long, or chunked and too long
    HttpAnswer a{413, "text/plain; charset=utf-8",
                 absl::StrCat("body: more than ", kMaxBodyBytes, " bytes\n")};
    Send(connection, a, head, "");
    return a.code;
  }
  if (const char* auth = mg_get_header(connection, "Authorization"); auth != nullptr) {
    request.authorization = auth;
  }
  const HttpAnswer answer = route.handle(request);
  Send(connection, answer, head, "");
  return answer.code;
}

}  // namespace fmpc
