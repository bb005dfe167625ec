fmpc_test(fmpc_model_test SOURCES model_pipeline_test.cc arx_test.cc validation_test.cc
  DEPS fmpc_model)
