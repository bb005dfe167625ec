#include "server/server.h"

#include <grpc/grpc.h>
#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>
#include <grpcpp/server_builder.h>
#include <grpcpp/support/server_interceptor.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>
#include <utility>
#include <vector>

#include "absl/base/thread_annotations.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/synchronization/mutex.h"
#include "core/base/status_macros.h"
#include "server/control_service.h"
#include "server/historian_service.h"
#include "server/http_endpoint.h"
#include "server/metrics.h"
#include "server/model_cache.h"
#include "server/model_refresher.h"
#include "server/models_service.h"
#include "server/operator_page.h"
#include "server/rebuild_worker.h"
#include "server/request_parse_interceptor.h"
#include "server/rule_set_builder.h"
#include "server/service_context.h"
#include "server/work_queue.h"
#include "storage/postgres/pg_store.h"
#include "storage/sqlite_store.h"
#include "storage/store.h"

namespace fmpc {
namespace {

// Calls the gRPC server has accepted and not yet finished (every service, health included).
class CallCounter {
 public:
  void Add() {
    absl::MutexLock lock(&mu_);
    ++calls_;
  }
  void Remove() {
    absl::MutexLock lock(&mu_);
    --calls_;
  }
  // True when no call is in flight, waiting until `deadline` at most.
  bool WaitForNone(absl::Time deadline) {
    absl::MutexLock lock(&mu_);
    return mu_.AwaitWithDeadline(absl::Condition(&IsZero, &calls_), deadline);
  }

 private:
  static bool IsZero(int64_t* n) { return *n == 0; }
  absl::Mutex mu_;
  int64_t calls_ ABSL_GUARDED_BY(mu_) = 0;
};

// gRPC creates one interceptor per call and destroys it when the call is over: its lifetime is
// the call's. It counts the call in flight (for the drain) and, when the status goes out,
// records the call's code and duration in the metrics.
class CountingInterceptor final : public grpc::experimental::Interceptor {
 public:
  CountingInterceptor(CallCounter* counter, Metrics* metrics, const char* method)
      : counter_(counter), metrics_(metrics), method_(method) {
    counter_->Add();
  }
  ~CountingInterceptor() override { counter_->Remove(); }
  void Intercept(grpc::experimental::InterceptorBatchMethods* methods) override {
    if (methods->QueryInterceptionHookPoint(
            grpc::experimental::InterceptionHookPoints::PRE_SEND_STATUS)) {
      const double seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
      // gRPC's codes are absl's, number for number.
      metrics_->RecordRpc(method_,
                          absl::StatusCodeToString(
                              static_cast<absl::StatusCode>(methods->GetSendStatus().error_code())),
                          seconds);
    }
    methods->Proceed();
  }

 private:
  CallCounter* counter_;
  Metrics* metrics_;
  const char* method_;  // gRPC's, valid for the call
  const std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

class CountingInterceptorFactory final
    : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  CountingInterceptorFactory(CallCounter* counter, Metrics* metrics)
      : counter_(counter), metrics_(metrics) {}
  grpc::experimental::Interceptor* CreateServerInterceptor(
      grpc::experimental::ServerRpcInfo* info) override {
    // A health Watch lasts as long as its client likes and is ended by Shutdown itself: counted,
    // it would hold every drain for the whole grace.
    if (std::strcmp(info->method(), "/grpc.health.v1.Health/Watch") == 0) return nullptr;
    return new CountingInterceptor(counter_, metrics_, info->method());
  }

 private:
  CallCounter* counter_;
  Metrics* metrics_;
};

}  // namespace

// Declaration order is destruction order in reverse: services and the gRPC server go first,
// then the workers, the store last.
struct FmpcServer::State {
  Metrics metrics;    // outlives everything that records into it
  CallCounter calls;  // outlives the gRPC server, whose calls' interceptors update it
  std::unique_ptr<Store> store;
  std::unique_ptr<Authenticator> authenticator;
  std::unique_ptr<WorkQueue> storage_queue;
  std::unique_ptr<RebuildWorker> rebuilds;
  std::unique_ptr<ModelCache> models;
  // PostgreSQL only: the other replicas' model changes into `models`.
  std::unique_ptr<ModelRefresher> refresher;
  std::unique_ptr<ControlEngine> control_engine;
  std::atomic<bool> ready{false};
  ServiceContext context;
  std::unique_ptr<HistorianService> historian;
  std::unique_ptr<ModelsService> models_service;
  std::unique_ptr<ControlService> control;
  std::unique_ptr<grpc::Server> server;
  std::unique_ptr<HttpEndpoint> http;  // reads the queues and the cache: goes first
};

namespace {

absl::StatusOr<std::string> ReadPem(const std::string& path, const char* field) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat(field, ": cannot read '", path, "'"));
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeCredentials(const TlsConfig& tls) {
  if (!tls.enabled()) return grpc::InsecureServerCredentials();
  grpc::SslServerCredentialsOptions options;
  grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
  FMPC_ASSIGN_OR_RETURN(pair.private_key, ReadPem(tls.key_path, "tls.key"));
  FMPC_ASSIGN_OR_RETURN(pair.cert_chain, ReadPem(tls.cert_path, "tls.cert"));
  options.pem_key_cert_pairs.push_back(std::move(pair));
  if (!tls.client_ca_path.empty()) {
    FMPC_ASSIGN_OR_RETURN(options.pem_root_certs, ReadPem(tls.client_ca_path, "tls.client_ca"));
    options.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  return grpc::SslServerCredentials(options);
}

}  // namespace

FmpcServer::FmpcServer(std::unique_ptr<State> state) : state_(std::move(state)) {}

FmpcServer::~FmpcServer() { Shutdown(absl::Seconds(5)); }

int FmpcServer::http_port() const { return state_->http != nullptr ? state_->http->port() : 0; }

namespace {

SqliteStoreOptions StoreOptions(const ServerConfig& config) {
  SqliteStoreOptions o;
  o.path = config.db_path;
  o.max_queued_samples = config.queues.ingest_samples;
  o.synchronous = config.storage.synchronous == "normal" ? SqliteStoreOptions::Synchronous::kNormal
                                                         : SqliteStoreOptions::Synchronous::kFull;
  o.wal_autocheckpoint_pages = config.storage.wal_autocheckpoint_pages;
  o.busy_timeout_ms = config.storage.busy_timeout_ms;
  o.max_database_bytes = config.storage.max_database_bytes;
  o.tail_points_per_tag = config.storage.tail_points_per_tag;
  o.tail_max_tags = config.storage.tail_max_tags;
  o.on_checkpoint = [](const absl::Status& status, int64_t failures_in_a_row) {
    if (status.ok()) {
      spdlog::info("event=checkpoint_recovered failures_before={}", failures_in_a_row);
    } else {
      spdlog::warn(
          "event=checkpoint_failed failures_in_a_row={} message=\"{}\" (commits still succeed; "
          "the WAL file grows until a checkpoint can write the database file)",
          failures_in_a_row, std::string(status.message()));
    }
  };
  return o;
}

PgStoreOptions PostgresOptions(const ServerConfig& config) {
  PgStoreOptions o;
  o.url = config.storage.url;
  o.replica_name = config.replica_name;
  o.connections = config.storage.connections;
  o.max_queued_samples = config.queues.ingest_samples;
  o.partition_days = config.storage.partition_days;
  o.retention_days = config.storage.retention_days;
  return o;
}

// The PostgreSQL store when the config names a URL, else the SQLite file.
absl::StatusOr<std::unique_ptr<Store>> OpenStore(const ServerConfig& config) {
  if (config.uses_postgres()) {
    FMPC_ASSIGN_OR_RETURN(std::unique_ptr<PgStore> store, PgStore::Open(PostgresOptions(config)));
    return std::unique_ptr<Store>(std::move(store));
  }
  FMPC_ASSIGN_OR_RETURN(std::unique_ptr<SqliteStore> store,
                        SqliteStore::Open(StoreOptions(config)));
  return std::unique_ptr<Store>(std::move(store));
}

}  // namespace

// The workers, the cache and the context every service shares, then the services.
void FmpcServer::MakeServices(const ServerConfig& config, State* state) {
  state->authenticator = std::make_unique<Authenticator>(config.tokens);
  state->storage_queue = std::make_unique<WorkQueue>("storage", 2, config.queues.storage);
  state->rebuilds = std::make_unique<RebuildWorker>(config.queues.rebuilds, BuildRuleSet);
  state->models = std::make_unique<ModelCache>(MakeStoredPredictors, config.max_horizon);
  state->control_engine = std::make_unique<ControlEngine>(config.queues.solves);
  ServiceContext& ctx = state->context;
  ctx.authenticator = state->authenticator.get();
  ctx.samples = state->store.get();
  ctx.repository = state->store.get();
  ctx.audit = state->store.get();
  ctx.rebuild_locks = state->store.get();
  ctx.metrics = &state->metrics;
  ctx.audit_moves_per_model = config.audit_moves_per_model;
  ctx.storage_queue = state->storage_queue.get();
  ctx.models = state->models.get();
  ctx.rebuilds = state->rebuilds.get();
  ctx.control = state->control_engine.get();
  ctx.max_horizon = config.max_horizon;
  ctx.ready = &state->ready;
  state->historian = std::make_unique<HistorianService>(&ctx);
  state->models_service = std::make_unique<ModelsService>(&ctx);
  state->control = std::make_unique<ControlService>(&ctx);
}

// The gRPC server on config.listen with the services, the interceptors, health and reflection;
// the bound port goes to `port`.
absl::Status FmpcServer::StartGrpc(const ServerConfig& config, State* state, int* port) {
  FMPC_ASSIGN_OR_RETURN(std::shared_ptr<grpc::ServerCredentials> credentials,
                        MakeCredentials(config.tls));
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  builder.AddListeningPort(config.listen, credentials, port);
  builder.SetMaxReceiveMessageSize(static_cast<int>(config.max_receive_message_bytes));
  std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> counting;
  counting.push_back(std::make_unique<CountingInterceptorFactory>(&state->calls, &state->metrics));
  counting.push_back(std::make_unique<RequestParseInterceptorFactory>());
  builder.experimental().SetInterceptorCreators(std::move(counting));
  builder.RegisterService(state->historian.get());
  builder.RegisterService(state->models_service.get());
  builder.RegisterService(state->control.get());
  state->server = builder.BuildAndStart();
  if (state->server == nullptr || *port == 0) {
    return absl::UnavailableError(absl::StrCat("listen: cannot bind '", config.listen, "'"));
  }
  return absl::OkStatus();
}

// GET /metrics and the operator page (server/operator_page.h) on config.http_listen.
absl::Status FmpcServer::StartHttp(const ServerConfig& config, State* state) {
  State& s = *state;
  std::vector<HttpRoute> routes =
      OperatorPageRoutes(s.server->InProcessChannel(grpc::ChannelArguments()));
  routes.push_back(HttpRoute{"/metrics", {"GET"}, [&s](const HttpRequest&) {
                               MetricsSnapshot snapshot;
                               snapshot.queue_depths = {
                                   {"storage", s.storage_queue->pending()},
                                   {"solver", s.control_engine->solver().queue_depth()}};
                               snapshot.active_rule_set_versions = s.models->ActiveVersions();
                               return HttpAnswer{200, "text/plain; version=0.0.4; charset=utf-8",
                                                 s.metrics.Render(snapshot)};
                             }});
  FMPC_ASSIGN_OR_RETURN(s.http, HttpEndpoint::Start(config.http_listen, std::move(routes)));
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<FmpcServer>> FmpcServer::Start(const ServerConfig& config) {
  FMPC_RETURN_IF_ERROR(config.Validate());
  auto state = std::make_unique<State>();
  FMPC_ASSIGN_OR_RETURN(state->store, OpenStore(config));
  MakeServices(config, state.get());
  int port = 0;
  FMPC_RETURN_IF_ERROR(StartGrpc(config, state.get(), &port));
  grpc::HealthCheckServiceInterface* health = state->server->GetHealthCheckService();
  if (health != nullptr) health->SetServingStatus(false);

  std::unique_ptr<FmpcServer> server(new FmpcServer(std::move(state)));
  server->port_ = port;
  State& s = *server->state_;
  const auto load_start = std::chrono::steady_clock::now();
  FMPC_RETURN_IF_ERROR(s.models->LoadAll(*s.store));
  if (config.uses_postgres()) {
    s.refresher = std::make_unique<ModelRefresher>(s.models.get(), s.store.get(),
                                                   absl::Milliseconds(config.storage.refresh_ms));
  }
  if (!config.http_listen.empty()) FMPC_RETURN_IF_ERROR(StartHttp(config, &s));
  s.ready.store(true);
  if (health != nullptr) health->SetServingStatus(true);
  spdlog::info("event=serving port={} http_port={} models={} load_seconds={:.3f} auth={} {}", port,
               s.http != nullptr ? s.http->port() : 0, s.models->size(),
               std::chrono::duration<double>(std::chrono::steady_clock::now() - load_start).count(),
               s.authenticator->enabled() ? "tokens" : "off", config.Describe());
  return server;
}

void FmpcServer::Shutdown(absl::Duration grace) {
  if (shut_down_) return;
  shut_down_ = true;
  State& s = *state_;
  const auto start = std::chrono::steady_clock::now();
  s.ready.store(false);
  grpc::HealthCheckServiceInterface* health = s.server->GetHealthCheckService();
  if (health != nullptr) health->SetServingStatus(false);
  // Lame duck first: the server still accepts calls, so a health check answers NOT_SERVING and
  // any other new call is refused UNAVAILABLE by its handler (AuthorizeCall sees `ready` false),
  // while the calls in flight (counted by the interceptor) finish, up to the grace. Stopping the
  // listener at once instead made health go straight from SERVING to unreachable, and calls
  // that arrived in the moment before the stop were cut by the cancellation below (CANCELLED).
  const absl::Time deadline = absl::Now() + grace;
  const bool drained = s.calls.WaitForNone(deadline);
  // grpc::Server::Shutdown stops accepting calls, sends GOAWAY and waits until every call has
  // finished AND every client has closed its connection, cancelling what is left at the
  // deadline. An idle gRPC client reads the GOAWAY only at its next poll (its backup poller runs
  // every 5 s), so an idle open channel used to hold the exit that long. So: Shutdown runs on a
  // helper thread while this one cancels what remains and disconnects every client at once.
  std::atomic<bool> stopped{false};
  std::thread stopper([&s, &stopped, deadline] {
    s.server->Shutdown(absl::ToChronoTime(deadline));
    stopped.store(true);
  });
  // Repeated until Shutdown returns: a connection accepted just before Shutdown took effect is
  // disconnected too. Within the grace, a call accepted in that moment is first given time to
  // be refused by its handler (microseconds), so that it answers UNAVAILABLE, not CANCELLED.
  while (!stopped.load()) {
    const absl::Time now = absl::Now();
    if (now < deadline) s.calls.WaitForNone(std::min(deadline, now + absl::Milliseconds(100)));
    grpc_server_cancel_all_calls(s.server->c_server());
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  stopper.join();
  s.server->Wait();
  if (!drained)
    spdlog::warn("event=drain_grace_expired grace_ms={}", absl::ToInt64Milliseconds(grace));
  s.refresher.reset();  // reads the store
  s.rebuilds->Shutdown();
  s.storage_queue->Shutdown();
  s.control_engine->Shutdown();
  const int64_t seconds_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                                 std::chrono::steady_clock::now() - start)
                                 .count();
  // The store's destructor commits what is queued, closes the readers, then the writer.
  s.store.reset();
  spdlog::info("event=stopped drain_ms={}", seconds_ms);
}

}  // namespace fmpc
