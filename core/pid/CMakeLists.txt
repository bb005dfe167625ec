# core/pid: PID/PI in velocity form, FOPDT identification + SIMC rules, derivative-free tuning.
fmpc_library(fmpc_pid
  SOURCES fopdt.cc pid.cc tuner.cc
  DEPS fmpc_base)
