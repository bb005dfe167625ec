fmpc_test(fmpc_client_unit_test SOURCES csv_samples_test.cc DEPS fmpc_client)

# Every executable says what it is: the project version and the git revision it was built from
# (fmpc-bench's test is in bench/server, which is configured after this folder).
foreach(exe fmpc fmpc-server fmpc-plant)
  if(FMPC_BUILD_TESTS AND TARGET ${exe})
    add_test(NAME Cli.VersionOf_${exe} COMMAND ${exe} --version)
    set_tests_properties(Cli.VersionOf_${exe} PROPERTIES
      PASS_REGULAR_EXPRESSION "^${exe} ${PROJECT_VERSION} \\(git ([0-9a-f]+|unknown)\\)")
  endif()
endforeach()
