// A dense, strictly convex quadratic program with bounds and two-sided linear rows, solved by
// the dual active-set method of Goldfarb & Idnani (Math. Programming 27, 1983):
//
//   min ½ xᵀ H x + gᵀ x   subject to   x_lo ≤ x ≤ x_hi,   a_lo ≤ A x ≤ a_hi
//
// Private to core/nmpc: the step of the SQP solver (sqp_solver.h). Sized for move problems (tens
// of variables and rows), where a dense factorization costs microseconds and the method's
// finite, exact termination matters more than sparsity. The dual method starts from the
// unconstrained minimum and adds violated constraints one at a time, so it needs no feasible
// starting point and detects an infeasible problem.
//
// Thread-safety: a pure function.
#ifndef FMPC_CORE_NMPC_INTERNAL_DENSE_QP_H_
#define FMPC_CORE_NMPC_INTERNAL_DENSE_QP_H_

#include <Eigen/Core>

namespace fmpc::internal {

struct DenseQp {
  Eigen::MatrixXd hessian;   // n × n, symmetric positive definite
  Eigen::VectorXd gradient;  // n
  Eigen::VectorXd x_lo;      // n, −inf where unbounded
  Eigen::VectorXd x_hi;      // n, +inf where unbounded
  Eigen::MatrixXd rows;      // m × n (m may be 0)
  Eigen::VectorXd row_lo;    // m, −inf where unbounded
  Eigen::VectorXd row_hi;    // m, +inf where unbounded
};

enum class DenseQpStatus {
  kOptimal,
  // No x satisfies the constraints (within the feasibility tolerance).
  kInfeasible,
  // The Hessian is not numerically positive definite.
  kNotConvex,
  // The active-set iteration cap was reached (a safety net; the method terminates in theory).
  kIterationLimit,
};

struct DenseQpSolution {
  DenseQpStatus status = DenseQpStatus::kIterationLimit;
  Eigen::VectorXd x;  // the minimizer when kOptimal
  int active_set_changes = 0;
};

// Constraint violations up to feasibility_tolerance · (1 + |bound|) are accepted.
DenseQpSolution SolveDenseQp(const DenseQp& qp, double feasibility_tolerance = 1e-10);

}  // namespace fmpc::internal

#endif  // FMPC_CORE_NMPC_INTERNAL_DENSE_QP_H_
