# client/: the C++ client library (fmpc_client) and the admin CLI fmpc.
fmpc_library(fmpc_client
  SOURCES connection.cc csv_samples.cc dcs_bridge.cc historian_import.cc model_spec_file.cc progress_bar.cc
          table.cc timestamp.cc
  DEPS fmpc_base fmpc_proto absl::status absl::statusor absl::strings absl::time
  SYSTEM_DEPS gRPC::grpc++ tomlplusplus::tomlplusplus)

# The CLI: its command groups in cli/ (one file per group), main in fmpc_main.cc.
fmpc_executable(fmpc
  SOURCES fmpc_main.cc cli/cli.cc cli/printers.cc cli/model_commands.cc cli/historian_commands.cc
          cli/control_commands.cc
  DEPS fmpc_version fmpc_client CLI11::CLI11)
# GCC 12 reports a false -Wnull-dereference inside libstdc++ as inlined from CLI11's
# StringTools.hpp (CLI::detail::split); it is not in our code.
target_compile_options(fmpc PRIVATE -Wno-null-dereference)

# The Python client (package fmpc): stubs generated at build time, PythonClient.EndToEnd.
add_subdirectory(python)
