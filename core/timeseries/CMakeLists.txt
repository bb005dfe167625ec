fmpc_library(fmpc_timeseries SOURCES scaling.cc time_grid.cc DEPS fmpc_base)
