fmpc_test(fmpc_model_test SOURCES model_pipeline_test.cc arx_test.cc validation_test.cc
  local_model_network_test.cc orders_test.cc noise_test.cc
  DEPS fmpc_model fmpc_testing)
