#include "server/operator_page.h"

#include <google/protobuf/struct.pb.h>
#include <google/protobuf/util/json_util.h>
#include <grpcpp/client_context.h>

#include <chrono>
#include <functional>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "fmpc/v1/control.grpc.pb.h"
#include "fmpc/v1/historian.grpc.pb.h"
#include "fmpc/v1/models.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "proto/proto_json.h"

namespace fmpc {

// server/web/operator_page.html, compiled in by cmake/FmpcEmbedText.cmake.
extern const char kOperatorPageHtml[];

namespace {

constexpr char kJson[] = "application/json; charset=utf-8";

int HttpCode(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::OUT_OF_RANGE:
    case grpc::StatusCode::FAILED_PRECONDITION:
      return 400;
    case grpc::StatusCode::UNAUTHENTICATED:
      return 401;
    case grpc::StatusCode::PERMISSION_DENIED:
      return 403;
    case grpc::StatusCode::NOT_FOUND:
      return 404;
    case grpc::StatusCode::RESOURCE_EXHAUSTED:
      return 429;
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED:
      return 503;
    default:
      return 500;
  }
}

HttpAnswer ErrorAnswer(int http_code, absl::StatusCode code, const std::string& message) {
  google::protobuf::Struct body;
  (*body.mutable_fields())["code"].set_string_value(absl::StatusCodeToString(code));
  (*body.mutable_fields())["message"].set_string_value(message);
  return HttpAnswer{http_code, kJson, ToProtoJson(body)};
}

template <typename Request, typename Response>
using StubCall = std::function<grpc::Status(grpc::ClientContext*, const Request&, Response*)>;

// POST /api/v1/`method`: the body as `Request`, the call in process, the answer as JSON.
template <typename Request, typename Response>
HttpRoute Gateway(const std::string& method, StubCall<Request, Response> call) {
  return HttpRoute{
      absl::StrCat("/api/v1/", method), {"POST"}, [method, call](const HttpRequest& http) {
        Request request;
        if (http.body.find_first_not_of(" \t\r\n") != std::string::npos) {
          const auto parsed = google::protobuf::util::JsonStringToMessage(http.body, &request);
          if (!parsed.ok()) {
            return ErrorAnswer(
                400, absl::StatusCode::kInvalidArgument,
                absl::StrCat("body: not a JSON ", Request::descriptor()->name(), " for ", method,
                             ": ", std::string(parsed.message()).substr(0, 200)));
          }
        }
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
        if (!http.authorization.empty()) context.AddMetadata("authorization", http.authorization);
        Response response;
        const grpc::Status s = call(&context, request, &response);
        if (!s.ok()) {
          return ErrorAnswer(HttpCode(s.error_code()),
                             static_cast<absl::StatusCode>(s.error_code()), s.error_message());
        }
        return HttpAnswer{200, kJson, ToProtoJson(response)};
      }};
}

}  // namespace

std::vector<HttpRoute> OperatorPageRoutes(const std::shared_ptr<grpc::Channel>& channel) {
  namespace v1 = fmpc::v1;
  namespace health = grpc::health::v1;
  std::shared_ptr<v1::Models::Stub> models = v1::Models::NewStub(channel);
  std::shared_ptr<v1::Control::Stub> control = v1::Control::NewStub(channel);
  std::shared_ptr<v1::Historian::Stub> historian = v1::Historian::NewStub(channel);
  std::shared_ptr<health::Health::Stub> checks = health::Health::NewStub(channel);
  std::vector<HttpRoute> routes;
  routes.push_back(
      HttpRoute{"/", {"GET"}, [](const HttpRequest&) {
                  return HttpAnswer{200, "text/html; charset=utf-8", kOperatorPageHtml};
                }});
  routes.push_back(Gateway<v1::ListModelsRequest, v1::ListModelsResponse>(
      "fmpc.v1.Models/ListModels",
      [models](auto* c, const auto& r, auto* a) { return models->ListModels(c, r, a); }));
  routes.push_back(Gateway<v1::GetModelRequest, v1::Model>(
      "fmpc.v1.Models/GetModel",
      [models](auto* c, const auto& r, auto* a) { return models->GetModel(c, r, a); }));
  routes.push_back(Gateway<v1::ListRuleSetsRequest, v1::ListRuleSetsResponse>(
      "fmpc.v1.Models/ListRuleSets",
      [models](auto* c, const auto& r, auto* a) { return models->ListRuleSets(c, r, a); }));
  routes.push_back(Gateway<v1::ListMovesRequest, v1::ListMovesResponse>(
      "fmpc.v1.Control/ListMoves",
      [control](auto* c, const auto& r, auto* a) { return control->ListMoves(c, r, a); }));
  routes.push_back(Gateway<v1::QueryRequest, v1::QueryResponse>(
      "fmpc.v1.Historian/Query",
      [historian](auto* c, const auto& r, auto* a) { return historian->Query(c, r, a); }));
  routes.push_back(Gateway<v1::ListTagsRequest, v1::ListTagsResponse>(
      "fmpc.v1.Historian/ListTags",
      [historian](auto* c, const auto& r, auto* a) { return historian->ListTags(c, r, a); }));
  routes.push_back(Gateway<health::HealthCheckRequest, health::HealthCheckResponse>(
      "grpc.health.v1.Health/Check",
      [checks](auto* c, const auto& r, auto* a) { return checks->Check(c, r, a); }));
  return routes;
}

}  // namespace fmpc
