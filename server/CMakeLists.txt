# server/: the gRPC service (fmpc_server_lib) and the fmpc-server executable.

# The operator page, served from inside the binary (server/operator_page.h).
set(_page_cc "${CMAKE_CURRENT_BINARY_DIR}/operator_page_html.cc")
add_custom_command(
  OUTPUT "${_page_cc}"
  COMMAND ${CMAKE_COMMAND} -DINPUT=${CMAKE_CURRENT_SOURCE_DIR}/web/operator_page.html
          -DOUTPUT=${_page_cc} -DSYMBOL=kOperatorPageHtml
          -P ${PROJECT_SOURCE_DIR}/cmake/FmpcEmbedText.cmake
  DEPENDS web/operator_page.html ${PROJECT_SOURCE_DIR}/cmake/FmpcEmbedText.cmake
  COMMENT "embed server/web/operator_page.html"
  VERBATIM)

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
    model_refresher.cc
    models_conversion.cc
    operator_page.cc
    "${_page_cc}"
    models_service.cc
    quoted.cc
    rebuild_worker.cc
    request_parse_interceptor.cc
    rule_set_builder.cc
    server.cc
    status_mapping.cc
    work_queue.cc
  DEPS fmpc_base fmpc_proto fmpc_storage fmpc_storage_postgres fmpc_model fmpc_nmpc absl::status absl::statusor absl::strings
       absl::synchronization absl::time
  SYSTEM_DEPS gRPC::grpc++ gRPC::grpc++_reflection tomlplusplus::tomlplusplus spdlog::spdlog
              fmpc_civetweb)

fmpc_executable(fmpc-server SOURCES main.cc DEPS fmpc_version fmpc_server_lib CLI11::CLI11)
