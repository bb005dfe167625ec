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

# A bad command line exits 2 with CLI11's message, and a global option may follow the
# subcommand (`fmpc model list --json`, here against no server: the parse must succeed before
# the call fails with 1).
foreach(exe fmpc fmpc-server fmpc-plant)
  if(FMPC_BUILD_TESTS AND TARGET ${exe})
    add_test(NAME Cli.UsageErrorExitsTwo_${exe}
             COMMAND sh -c "\"$<TARGET_FILE:${exe}>\" --no-such-option; test $? -eq 2")
  endif()
endforeach()
if(FMPC_BUILD_TESTS AND TARGET fmpc)
  add_test(NAME Cli.GlobalOptionAfterTheSubcommand
           COMMAND sh -c "\"$<TARGET_FILE:fmpc>\" model list --json --server 127.0.0.1:1 --timeout 1; test $? -eq 1")
endif()
if(FMPC_BUILD_TESTS AND TARGET fmpc)
  add_test(NAME Cli.HelpShowsDefaults COMMAND fmpc --help)
  set_tests_properties(Cli.HelpShowsDefaults PROPERTIES
    PASS_REGULAR_EXPRESSION "--timeout INT:INT in \\[1 - 86400\\]=30")
endif()
