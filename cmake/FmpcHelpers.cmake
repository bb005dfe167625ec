# Helpers shared by every folder: warnings for the project's own code and the test wrapper.

# fmpc_warnings(target): strict warnings on the project's own code only (never on generated
# protobuf sources or third-party headers, which are included as SYSTEM).
function(fmpc_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
                                           -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
                                           -Wunused -Woverloaded-virtual -Wnull-dereference
                                           -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
  if(FMPC_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

# fmpc_library(name SOURCES ... DEPS ...): one library target for one folder.
function(fmpc_library name)
  cmake_parse_arguments(ARG "INTERFACE" "" "SOURCES;DEPS;SYSTEM_DEPS" ${ARGN})
  if(ARG_INTERFACE OR NOT ARG_SOURCES)
    add_library(${name} INTERFACE)
    target_include_directories(${name} INTERFACE ${PROJECT_SOURCE_DIR})
    target_link_libraries(${name} INTERFACE ${ARG_DEPS} ${ARG_SYSTEM_DEPS})
  else()
    add_library(${name} STATIC ${ARG_SOURCES})
    target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR})
    target_link_libraries(${name} PUBLIC ${ARG_DEPS} ${ARG_SYSTEM_DEPS})
    fmpc_warnings(${name})
  endif()
endfunction()

# fmpc_test(name SOURCES ... DEPS ...): a GoogleTest executable discovered by ctest.
# Tests run from the build tree with FMPC_SOURCE_DIR pointing at the checkout (for test data).
function(fmpc_test name)
  if(NOT FMPC_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE FMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             FMPC_BINARY_DIR="${PROJECT_BINARY_DIR}")
  fmpc_warnings(${name})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}")
endfunction()

# fmpc_benchmark(name SOURCES ... DEPS ...): a Google Benchmark program (not run by ctest).
function(fmpc_benchmark name)
  if(NOT FMPC_BUILD_BENCH)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark)
  fmpc_warnings(${name})
endfunction()
