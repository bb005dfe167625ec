# client/: the C++ client library (fmpc_client) and the admin CLI fmpc.
fmpc_library(fmpc_client
  SOURCES csv_samples.cc timestamp.cc
  DEPS absl::status absl::statusor absl::strings absl::time)
