fmpc_library(fmpc_base INTERFACE DEPS absl::status absl::statusor absl::strings Eigen3::Eigen)
