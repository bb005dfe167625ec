# core/model: the one model pipeline (definition, build, predictor, window) over timeseries,
# rules and fractal.
fmpc_library(fmpc_model
  SOURCES model_definition.cc model_pipeline.cc arx.cc validation.cc output_range.cc
          local_model_network.cc orders.cc noise.cc supported_predictor.cc
  DEPS fmpc_base fmpc_timeseries fmpc_rules fmpc_fractal fmpc_predictor fmpc_linear_predictor absl::status
       absl::statusor absl::strings)
