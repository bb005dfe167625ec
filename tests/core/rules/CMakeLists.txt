fmpc_test(fmpc_rules_test SOURCES binary_io_test.cc DEPS fmpc_rules)
