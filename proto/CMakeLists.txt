# The only target that runs protoc: fmpc_proto holds the generated messages and gRPC stubs of
# fmpc.v1 (and grpc.health.v1 client stubs), and the JSON printer of proto_json.h. Generated code lands in the build tree and is
# included as SYSTEM, so it is compiled without the project's -Werror warnings.
set(FMPC_PROTO_FILES
    fmpc/v1/common.proto
    fmpc/v1/historian.proto
    fmpc/v1/models.proto
    fmpc/v1/control.proto
    fmpc/v1/loop.proto
    grpc/health/v1/health.proto)

set(_gen_dir "${CMAKE_CURRENT_BINARY_DIR}/gen")
file(MAKE_DIRECTORY "${_gen_dir}")
set(_all_protos "")
foreach(_p ${FMPC_PROTO_FILES})
  list(APPEND _all_protos "${CMAKE_CURRENT_SOURCE_DIR}/${_p}")
endforeach()

set(_gen_srcs "")
set(_gen_hdrs "")
foreach(_p ${FMPC_PROTO_FILES})
  string(REGEX REPLACE "\\.proto$" "" _base "${_p}")
  set(_out "${_gen_dir}/${_base}.pb.cc;${_gen_dir}/${_base}.pb.h;"
           "${_gen_dir}/${_base}.grpc.pb.cc;${_gen_dir}/${_base}.grpc.pb.h")
  add_custom_command(
    OUTPUT ${_out}
    COMMAND protobuf::protoc
    ARGS --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
         --cpp_out=${_gen_dir}
         --grpc_out=${_gen_dir}
         --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
         ${CMAKE_CURRENT_SOURCE_DIR}/${_p}
    DEPENDS ${_all_protos} protobuf::protoc gRPC::grpc_cpp_plugin
    COMMENT "protoc ${_p}"
    VERBATIM)
  list(APPEND _gen_srcs "${_gen_dir}/${_base}.pb.cc" "${_gen_dir}/${_base}.grpc.pb.cc")
  list(APPEND _gen_hdrs "${_gen_dir}/${_base}.pb.h" "${_gen_dir}/${_base}.grpc.pb.h")
endforeach()

# proto_json.cc: the one JSON printer of the project's messages (proto_json.h).
add_library(fmpc_proto STATIC ${_gen_srcs} ${_gen_hdrs} proto_json.cc)
# SYSTEM: users of the generated headers do not get our warnings on them either.
target_include_directories(fmpc_proto SYSTEM PUBLIC "${_gen_dir}")
target_include_directories(fmpc_proto PUBLIC "${PROJECT_SOURCE_DIR}")
target_link_libraries(fmpc_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
set_target_properties(fmpc_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)
# The generated headers alone, without compiling anything: what deploy/lint.sh --tidy needs
# before clang-tidy can parse the sources that include them.
add_custom_target(fmpc_proto_headers DEPENDS ${_gen_hdrs})
add_dependencies(fmpc_proto fmpc_proto_headers)
