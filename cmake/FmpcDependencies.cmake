# Every third-party dependency, found once. All come from Debian packages (deploy/install-deps.sh).
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(absl REQUIRED CONFIG)
find_package(GTest REQUIRED CONFIG)
find_package(benchmark REQUIRED CONFIG)
find_package(SUNDIALS REQUIRED CONFIG)
find_package(SQLite3 REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC REQUIRED CONFIG)
find_package(CLI11 REQUIRED CONFIG)
find_package(spdlog REQUIRED CONFIG)
find_package(nanoflann REQUIRED CONFIG)
find_package(tomlplusplus REQUIRED CONFIG)
find_package(nlohmann_json 3.11 REQUIRED CONFIG)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)
# civetweb (the HTTP port: /metrics). Debian's CMake package also names the civetweb
# executable, which libcivetweb-dev does not install, so the library is found directly.
find_path(CIVETWEB_INCLUDE_DIR civetweb.h REQUIRED)
find_library(CIVETWEB_LIBRARY civetweb REQUIRED)
add_library(fmpc_civetweb INTERFACE IMPORTED)
set_target_properties(fmpc_civetweb PROPERTIES
  INTERFACE_INCLUDE_DIRECTORIES "${CIVETWEB_INCLUDE_DIR}"
  INTERFACE_LINK_LIBRARIES "${CIVETWEB_LIBRARY}")

# Eigen, Ipopt and nanoflann headers are third-party: never let their warnings fail our build.
foreach(tgt Eigen3::Eigen PkgConfig::IPOPT nanoflann::nanoflann)
  get_target_property(_inc ${tgt} INTERFACE_INCLUDE_DIRECTORIES)
  if(_inc)
    set_target_properties(${tgt} PROPERTIES INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${_inc}")
  endif()
endforeach()
