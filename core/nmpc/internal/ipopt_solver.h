// One Ipopt solve of a fmpc::MoveProblem. Private to core/nmpc: fmpc::Nmpc is the entry point.
//
// Thread-safety: Ipopt 3.11.9 with MUMPS is not thread-safe. SolveMoveProblem serializes every
// call in the process on one mutex as a safety net; the server still routes all solves through
// fmpc::SolverThread so that waiting happens in its bounded queue, not on this mutex.
#ifndef FMPC_CORE_NMPC_INTERNAL_IPOPT_SOLVER_H_
#define FMPC_CORE_NMPC_INTERNAL_IPOPT_SOLVER_H_

#include <Eigen/Core>
#include <chrono>
#include <memory>

#include "core/nmpc/internal/move_solver.h"
#include "core/nmpc/problem.h"

namespace fmpc::internal {

// An IpoptApplication kept across solves. When a problem has the structure of the previous one
// (variables, constraints, Hessian mode), the solve goes through ReOptimizeTNLP, which keeps
// Ipopt's algorithm objects and MUMPS' symbolic analysis. One session per Nmpc rung. Not
// thread-safe by itself (every solve also takes the process-wide Ipopt lock).
class IpoptSession {
 public:
  IpoptSession();
  ~IpoptSession();
  IpoptSession(const IpoptSession&) = delete;
  IpoptSession& operator=(const IpoptSession&) = delete;

  // Solves from x0 (projected onto the bounds first). Never throws. `problem` must stay alive
  // for the duration of the call only.
  MoveSolution Solve(const MoveProblem& problem, const Eigen::VectorXd& x0,
                     const SolverSettings& settings) noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A one-off solve in a fresh session.
MoveSolution SolveMoveProblem(const MoveProblem& problem, const Eigen::VectorXd& x0,
                              const SolverSettings& settings) noexcept;

}  // namespace fmpc::internal

#endif  // FMPC_CORE_NMPC_INTERNAL_IPOPT_SOLVER_H_
