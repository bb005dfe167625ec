# client/python: the Python client (package fmpc). Its fmpc.v1 stubs are generated into
# ${CMAKE_CURRENT_BINARY_DIR}/stubs at build time (generate_stubs.py: protoc +
# grpc_python_plugin); ctest PythonClient.EndToEnd runs tests/test_end_to_end.py against the
# fmpc-server of this build, with PYTHONPATH=stubs:client/python (nothing is pip-installed).
# The test needs Debian's python3-grpcio and python3-protobuf (deploy/install-deps.sh); without
# them it reports itself skipped (exit 77), it does not fail.
set(FMPC_PYTHON "/usr/bin/python3" CACHE FILEPATH
    "Python for the Python client's stubs and test (Debian's, with python3-grpcio)")

if(NOT EXISTS "${FMPC_PYTHON}")
  message(STATUS "client/python: no ${FMPC_PYTHON}; Python stubs and PythonClient.EndToEnd skipped")
  return()
endif()
if(TARGET gRPC::grpc_python_plugin)
  set(_grpc_python_plugin "$<TARGET_FILE:gRPC::grpc_python_plugin>")
else()
  find_program(FMPC_GRPC_PYTHON_PLUGIN grpc_python_plugin)
  if(NOT FMPC_GRPC_PYTHON_PLUGIN)
    message(STATUS "client/python: no grpc_python_plugin (protobuf-compiler-grpc); "
                   "Python stubs and PythonClient.EndToEnd skipped")
    return()
  endif()
  set(_grpc_python_plugin "${FMPC_GRPC_PYTHON_PLUGIN}")
endif()

set(_stubs "${CMAKE_CURRENT_BINARY_DIR}/stubs")
file(GLOB _protos CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/proto/fmpc/v1/*.proto")
set(_outputs "${_stubs}/fmpc/v1/__init__.py")
foreach(_p ${_protos})
  get_filename_component(_name "${_p}" NAME_WE)
  list(APPEND _outputs "${_stubs}/fmpc/v1/${_name}_pb2.py" "${_stubs}/fmpc/v1/${_name}_pb2.pyi"
                       "${_stubs}/fmpc/v1/${_name}_pb2_grpc.py")
endforeach()

add_custom_command(
  OUTPUT ${_outputs}
  COMMAND "${FMPC_PYTHON}" "${CMAKE_CURRENT_SOURCE_DIR}/generate_stubs.py"
          --proto-dir "${PROJECT_SOURCE_DIR}/proto" --out "${_stubs}"
          --protoc "$<TARGET_FILE:protobuf::protoc>" --grpc-plugin "${_grpc_python_plugin}"
  DEPENDS ${_protos} "${CMAKE_CURRENT_SOURCE_DIR}/generate_stubs.py" protobuf::protoc
  COMMENT "Python stubs of fmpc.v1 (client/python)"
  VERBATIM)
add_custom_target(fmpc_python_stubs ALL DEPENDS ${_outputs})

if(FMPC_BUILD_TESTS AND TARGET fmpc-server)
  add_test(NAME PythonClient.EndToEnd
           COMMAND "${FMPC_PYTHON}" -m unittest -v test_end_to_end
           WORKING_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/tests")
  set(_env "PYTHONPATH=${_stubs}:${CMAKE_CURRENT_SOURCE_DIR}"
           "FMPC_SERVER_BINARY=$<TARGET_FILE:fmpc-server>"
           "PYTHONDONTWRITEBYTECODE=1")  # the test runs in the source tree
  set_tests_properties(PythonClient.EndToEnd PROPERTIES
    ENVIRONMENT "${_env}"
    SKIP_RETURN_CODE 77
    TIMEOUT 300
    LABELS integration)
endif()
