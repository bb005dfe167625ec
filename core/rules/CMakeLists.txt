fmpc_library(fmpc_rules
  SOURCES binary_io.cc model_spec.cc raw_rule_set.cc raw_rule_predictor.cc internal/rule_index.cc
  DEPS fmpc_base fmpc_autodiff fmpc_predictor fmpc_timeseries absl::flat_hash_map nanoflann::nanoflann)
