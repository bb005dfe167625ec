# Helpers shared by every folder: warnings for the project's own code and the program wrappers.

# fmpc_sanitizers(): applies FMPC_SANITIZE to every target defined after it (the project's own
# code, including the generated protobuf sources; the Debian libraries stay uninstrumented).
#   address: ASan + UBSan; any undefined behaviour aborts (-fno-sanitize-recover) so ctest fails.
#   thread:  TSan.
# Called once from the top-level CMakeLists.txt, after FmpcDependencies, before any
# add_subdirectory.
function(fmpc_sanitizers)
  if(FMPC_SANITIZE STREQUAL "")
    return()
  elseif(FMPC_SANITIZE STREQUAL "address")
    set(_flags -fsanitize=address,undefined -fno-sanitize-recover=undefined)
    # GCC 12's -Wmaybe-uninitialized misfires inside libstdc++'s <regex> under the sanitizers
    # (tests/server/security_test.cc stopped the gcc ASan build); it stays on in normal builds.
    add_compile_options(-Wno-maybe-uninitialized)
  elseif(FMPC_SANITIZE STREQUAL "thread")
    set(_flags -fsanitize=thread)
  else()
    message(FATAL_ERROR "FMPC_SANITIZE: must be empty, address or thread, got '${FMPC_SANITIZE}'")
  endif()
  add_compile_options(${_flags} -fno-omit-frame-pointer)
  add_link_options(${_flags})
  add_compile_definitions(FMPC_SANITIZE_${FMPC_SANITIZE})
  if(FMPC_SANITIZE STREQUAL "thread")
    # Debian's absl is not instrumented: give TSan absl::Mutex's happens-before edges (see the
    # file's comment) in every target, instead of suppressing the false reports they cause.
    add_library(fmpc_tsan_absl_sync OBJECT
                ${PROJECT_SOURCE_DIR}/deploy/sanitizers/tsan_absl_sync.cc)
    target_link_libraries(fmpc_tsan_absl_sync PUBLIC absl::synchronization ${CMAKE_DL_LIBS})
    link_libraries(fmpc_tsan_absl_sync)
    # Debian's libprotobuf is not instrumented either, and one of its headers changes a class's
    # layout under TSan: read it as the library was built (see the wrapper's comment).
    include_directories(BEFORE SYSTEM ${PROJECT_SOURCE_DIR}/deploy/sanitizers/tsan_include)
  endif()
endfunction()

# fmpc_warnings(target): strict warnings on the project's own code only (never on generated
# protobuf sources or third-party headers, which are included as SYSTEM).
function(fmpc_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
                                           -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
                                           -Wunused -Woverloaded-virtual -Wnull-dereference
                                           -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough)
  # clang checks absl's lock annotations (ABSL_GUARDED_BY, ABSL_EXCLUSIVE_LOCKS_REQUIRED …);
  # GCC ignores them. deploy/lint.sh --thread-safety builds the annotated targets with clang.
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    target_compile_options(${target} PRIVATE -Wthread-safety)
  endif()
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

# fmpc_executable(name SOURCES ... DEPS ...): one program of the project's own code, linked
# with DEPS and built with its warnings; the tests, benchmarks and fuzzers below are such
# programs too.
function(fmpc_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS})
  fmpc_warnings(${name})
endfunction()

# fmpc_test(name SOURCES ... DEPS ...): a GoogleTest executable discovered by ctest.
# Tests run from the build tree with FMPC_SOURCE_DIR pointing at the checkout (for test data).
function(fmpc_test name)
  if(NOT FMPC_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  fmpc_executable(${name} SOURCES ${ARG_SOURCES} DEPS ${ARG_DEPS} GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE FMPC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             FMPC_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${ARG_LABELS}")
endfunction()

# fmpc_benchmark(name SOURCES ... DEPS ...): a Google Benchmark program (not run by ctest).
function(fmpc_benchmark name)
  if(FMPC_BUILD_BENCH)
    fmpc_executable(${name} ${ARGN})
    target_link_libraries(${name} PRIVATE benchmark::benchmark)
  endif()
endfunction()
