# Shared test helpers: small simulators for tests and benchmarks (not the production plants).
fmpc_library(fmpc_core_testing SOURCES cstr_test_plant.cc DEPS Eigen3::Eigen)
