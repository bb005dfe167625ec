# The Predictor interface (predictor.h), the contract between the NMPC and every model family,
# and the one check of its arguments, in a target of its own so that rules, fractal and model
# depend on it without the solver.
fmpc_library(fmpc_predictor SOURCES predictor.cc DEPS fmpc_base absl::strings absl::status)
# The LTI ARX predictor: the linear baseline the model pipeline fits, and the NMPC tests' model.
fmpc_library(fmpc_linear_predictor SOURCES linear_predictor.cc DEPS fmpc_predictor absl::strings)
# NMPC (eq. 4, 7): the problem, its solvers (Ipopt; SQP over a dense QP), the fallback ladder, the solver
# thread, and the LTI predictor used as baseline and test model.
fmpc_library(fmpc_nmpc
  SOURCES problem.cc nmpc.cc solver_thread.cc internal/ipopt_solver.cc internal/dense_qp.cc
          internal/sqp_solver.cc
  DEPS fmpc_base fmpc_autodiff fmpc_predictor fmpc_linear_predictor absl::synchronization absl::strings absl::status absl::statusor
       PkgConfig::IPOPT Threads::Threads)
