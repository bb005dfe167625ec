#include "server/server.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <fstream>
#include <sstream>
#include <utility>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/security/server_credentials.h>
#include <grpcpp/server_builder.h>

#include "absl/strings/str_cat.h"
#include "core/base/status_macros.h"
#include "server/control_service.h"
#include "server/historian_service.h"
#include "server/model_cache.h"
#include "server/models_service.h"
#include "server/rebuild_worker.h"
#include "server/rule_set_builder.h"
#include "server/service_context.h"
#include "server/work_queue.h"
#include "storage/sqlite_store.h"

namespace fmpc {

// Declaration order is destruction order in reverse: services and the gRPC server go first,
// then the workers, the store last.
struct FmpcServer::State {
  std::unique_ptr<SqliteStore> store;
  std::unique_ptr<Authenticator> authenticator;
  std::unique_ptr<WorkQueue> storage_queue;
  std::unique_ptr<RebuildWorker> rebuilds;
  std::unique_ptr<ModelCache> models;
  std::unique_ptr<ControlEngine> control_engine;
  std::atomic<bool> ready{false};
  ServiceContext context;
  std::unique_ptr<HistorianService> historian;
  std::unique_ptr<ModelsService> models_service;
  std::unique_ptr<ControlService> control;
  std::unique_ptr<grpc::Server> server;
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
    options.client_certificate_request =
        GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  return grpc::SslServerCredentials(options);
}

}  // namespace

FmpcServer::FmpcServer(std::unique_ptr<State> state) : state_(std::move(state)) {}

FmpcServer::~FmpcServer() { Shutdown(absl::Seconds(5)); }

absl::StatusOr<std::unique_ptr<FmpcServer>> FmpcServer::Start(const ServerConfig& config) {
  FMPC_RETURN_IF_ERROR(config.Validate());
  auto state = std::make_unique<State>();
  SqliteStoreOptions store_options;
  store_options.path = config.db_path;
  store_options.max_queued_samples = config.queues.ingest_samples;
  FMPC_ASSIGN_OR_RETURN(state->store, SqliteStore::Open(store_options));
  FMPC_ASSIGN_OR_RETURN(std::shared_ptr<grpc::ServerCredentials> credentials,
                        MakeCredentials(config.tls));

  state->authenticator = std::make_unique<Authenticator>(config.tokens);
  state->storage_queue = std::make_unique<WorkQueue>("storage", 2, config.queues.storage);
  state->rebuilds = std::make_unique<RebuildWorker>(config.queues.rebuilds, BuildRuleSet);
  state->models = std::make_unique<ModelCache>(MakePredictor);
  state->control_engine = std::make_unique<ControlEngine>(config.queues.solves);

  ServiceContext& ctx = state->context;
  ctx.authenticator = state->authenticator.get();
  ctx.samples = state->store.get();
  ctx.repository = state->store.get();
  ctx.storage_queue = state->storage_queue.get();
  ctx.models = state->models.get();
  ctx.rebuilds = state->rebuilds.get();
  ctx.control = state->control_engine.get();
  ctx.max_horizon = config.max_horizon;
  ctx.ready = &state->ready;
  state->historian = std::make_unique<HistorianService>(&ctx);
  state->models_service = std::make_unique<ModelsService>(&ctx);
  state->control = std::make_unique<ControlService>(&ctx);

  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  int port = 0;
  builder.AddListeningPort(config.listen, credentials, &port);
  builder.SetMaxReceiveMessageSize(static_cast<int>(config.max_receive_message_bytes));
  builder.RegisterService(state->historian.get());
  builder.RegisterService(state->models_service.get());
  builder.RegisterService(state->control.get());
  state->server = builder.BuildAndStart();
  if (state->server == nullptr || port == 0) {
    return absl::UnavailableError(absl::StrCat("listen: cannot bind '", config.listen, "'"));
  }
  grpc::HealthCheckServiceInterface* health = state->server->GetHealthCheckService();
  if (health != nullptr) health->SetServingStatus(false);

  std::unique_ptr<FmpcServer> server(new FmpcServer(std::move(state)));
  server->port_ = port;
  State& s = *server->state_;
  const auto load_start = std::chrono::steady_clock::now();
  FMPC_RETURN_IF_ERROR(s.models->LoadAll(*s.store));
  s.ready.store(true);
  if (health != nullptr) health->SetServingStatus(true);
  spdlog::info("event=serving port={} models={} load_seconds={:.3f} auth={} {}", port,
               s.models->size(),
               std::chrono::duration<double>(std::chrono::steady_clock::now() - load_start)
                   .count(),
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
  // Stops accepting calls, waits for in-flight ones up to the deadline, then cancels the rest.
  s.server->Shutdown(std::chrono::system_clock::now() + absl::ToChronoMilliseconds(grace));
  s.server->Wait();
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
