# server/: the gRPC service (fmpc_server_lib) and the fmpc-server executable.
fmpc_library(fmpc_server_lib
  SOURCES
    auth.cc
    call_auth.cc
    config.cc
    control_conversion.cc
    control_service.cc
    historian_conversion.cc
    historian_service.cc
    http_endpoint.cc
    listen_policy.cc
    logging.cc
    metrics.cc
    model_cache.cc
    models_conversion.cc
    models_service.cc
    quoted.cc
    rebuild_worker.cc
    request_parse_interceptor.cc
    rule_set_builder.cc
    server.cc
    status_mapping.cc
    work_queue.cc
  DEPS fmpc_base fmpc_proto fmpc_storage fmpc_model fmpc_nmpc absl::status absl::statusor absl::strings
       absl::synchronization absl::time
  SYSTEM_DEPS gRPC::grpc++ gRPC::grpc++_reflection tomlplusplus::tomlplusplus spdlog::spdlog
              fmpc_civetweb)

add_executable(fmpc-server main.cc)
target_link_libraries(fmpc-server PRIVATE fmpc_version)
target_link_libraries(fmpc-server PRIVATE fmpc_server_lib CLI11::CLI11)
fmpc_warnings(fmpc-server)
