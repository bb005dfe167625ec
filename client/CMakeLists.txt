# client/: the C++ client library (fmpc_client) and the admin CLI fmpc.
fmpc_library(fmpc_client
  SOURCES connection.cc csv_samples.cc timestamp.cc
  DEPS fmpc_proto absl::status absl::statusor absl::strings absl::time
  SYSTEM_DEPS gRPC::grpc++)
