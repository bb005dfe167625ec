# server/: the gRPC service (fmpc_server_lib) and the fmpc-server executable.
fmpc_library(fmpc_server_lib
  SOURCES auth.cc config.cc listen_policy.cc status_mapping.cc
  DEPS fmpc_base absl::status absl::statusor absl::strings
  SYSTEM_DEPS gRPC::grpc++ tomlplusplus::tomlplusplus spdlog::spdlog)
