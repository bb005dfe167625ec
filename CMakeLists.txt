cmake_minimum_required(VERSION 3.25)
project(fractal_mpc VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(FMPC_WERROR "Treat warnings in the project's own code as errors" ON)
option(FMPC_BUILD_TESTS "Build the GoogleTest suites" ON)
option(FMPC_BUILD_BENCH "Build the Google Benchmark programs" ON)

set(FMPC_SANITIZE "" CACHE STRING
    "Sanitizer for the project's own targets: empty, address (ASan+UBSan) or thread (TSan)")
set_property(CACHE FMPC_SANITIZE PROPERTY STRINGS "" address thread)
option(FMPC_FUZZ "Build the libFuzzer targets under fuzz/ (clang only)" OFF)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(FmpcHelpers)
include(FmpcDependencies)
include(FmpcVersion)
fmpc_sanitizers()
if(FMPC_FUZZ)
  # libFuzzer (deploy/fuzz.sh) needs clang; all code gets its coverage instrumentation.
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "FMPC_FUZZ=ON needs clang (CXX=clang++), got ${CMAKE_CXX_COMPILER_ID}")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

if(FMPC_BUILD_TESTS)
  enable_testing()
  include(GoogleTest)
endif()

# Folders in dependency order: the arrows point server -> storage -> core, plants -> client, core,
# experiments (the application that reproduces the paper) -> plants, client, and the fmpc-server
# binary; testing/ (helpers shared by tests and benchmarks) comes before both.
foreach(dir core proto storage server client plants experiments testing tests bench)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt")
    add_subdirectory(${dir})
  endif()
endforeach()

include(FmpcInstall)

# fuzz/: the libFuzzer targets with FMPC_FUZZ (clang, deploy/fuzz.sh); in a normal build with
# tests, the same targets as a bounded corpus-and-mutation run in ctest (Fuzz.*).
if((FMPC_FUZZ OR FMPC_BUILD_TESTS) AND EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/CMakeLists.txt")
  add_subdirectory(fuzz)
endif()
