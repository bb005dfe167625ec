fmpc_test(fmpc_model_test SOURCES model_pipeline_test.cc DEPS fmpc_model)
