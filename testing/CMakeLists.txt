# testing/: helpers shared by the tests and the benchmarks — a small RK4 CSTR with its PRBS for
# the core suites that need identification data without the CVODES plants, and the sanitizer
# time scale. Built when tests or benchmarks are.
fmpc_library(fmpc_testing SOURCES cstr_test_plant.cc DEPS Eigen3::Eigen)

# The PostgreSQL test cluster's databases (testing/postgres.h).
fmpc_library(fmpc_testing_postgres SOURCES postgres.cc DEPS PkgConfig::LIBPQ absl::status absl::strings)
target_compile_definitions(fmpc_testing_postgres PRIVATE FMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Both stores by name, for the storage suites parameterized over them (testing/store_backends.h).
if(FMPC_BUILD_TESTS)
  fmpc_library(fmpc_testing_stores SOURCES store_backends.cc
    DEPS fmpc_testing_postgres fmpc_storage fmpc_storage_postgres GTest::gtest)
endif()
