# NMPC (eq. 4, 7): the problem, the Ipopt solver behind it, the fallback ladder, the solver
# thread, and the LTI predictor used as baseline and test model.
fmpc_library(fmpc_nmpc
  SOURCES problem.cc nmpc.cc solver_thread.cc linear_predictor.cc internal/ipopt_solver.cc
  DEPS fmpc_base fmpc_autodiff absl::synchronization absl::strings absl::status absl::statusor
       PkgConfig::IPOPT Threads::Threads)
