fmpc_library(fmpc_rules
  SOURCES binary_io.cc
  DEPS fmpc_base fmpc_autodiff nanoflann::nanoflann)
