fmpc_test(fmpc_client_unit_test SOURCES csv_samples_test.cc DEPS fmpc_client)
