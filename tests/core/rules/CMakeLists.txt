fmpc_test(fmpc_rules_test
  SOURCES binary_io_test.cc model_spec_test.cc raw_rule_set_test.cc raw_rule_predictor_test.cc
          rule_index_test.cc historian_to_prediction_test.cc
  DEPS fmpc_rules)
