# core/fractal: incremental rules R2, the fractal operator τ, fractal dimension, prediction χ.
fmpc_library(fmpc_fractal
  SOURCES incremental_rules.cc fractal_reducer.cc fractal_rule_set.cc fractal_dimension.cc
          fractal_predictor.cc hybrid_predictor.cc internal/direction_tree.cc
  DEPS fmpc_base fmpc_autodiff fmpc_predictor fmpc_rules
  SYSTEM_DEPS nanoflann::nanoflann)
