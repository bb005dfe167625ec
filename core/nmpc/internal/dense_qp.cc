#include "core/nmpc/internal/dense_qp.h"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>
#include <vector>

namespace fmpc::internal {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The constraints as one-sided rows nᵢᵀx ≥ bᵢ (a bound or a row side that is finite).
struct Inequalities {
  Eigen::MatrixXd normals;  // n × p
  Eigen::VectorXd bounds;   // p
};

Inequalities OneSided(const DenseQp& qp) {
  const Eigen::Index n = qp.gradient.size();
  std::vector<Eigen::VectorXd> normals;
  std::vector<double> bounds;
  auto add = [&](const Eigen::VectorXd& normal, double bound) {
    normals.push_back(normal);
    bounds.push_back(bound);
  };
  for (Eigen::Index j = 0; j < n; ++j) {
    const Eigen::VectorXd e = Eigen::VectorXd::Unit(n, j);
    if (std::isfinite(qp.x_lo[j])) add(e, qp.x_lo[j]);
    if (std::isfinite(qp.x_hi[j])) add(-e, -qp.x_hi[j]);
  }
  for (Eigen::Index i = 0; i < qp.rows.rows(); ++i) {
    const Eigen::VectorXd a = qp.rows.row(i).transpose();
    if (std::isfinite(qp.row_lo[i])) add(a, qp.row_lo[i]);
    if (std::isfinite(qp.row_hi[i])) add(-a, -qp.row_hi[i]);
  }
  Inequalities out{Eigen::MatrixXd(n, static_cast<Eigen::Index>(normals.size())),
                   Eigen::VectorXd(static_cast<Eigen::Index>(bounds.size()))};
  for (size_t i = 0; i < normals.size(); ++i) {
    out.normals.col(static_cast<Eigen::Index>(i)) = normals[i];
    out.bounds[static_cast<Eigen::Index>(i)] = bounds[i];
  }
  return out;
}

// A plane rotation [c s; −s c] that maps (a, b) to (hypot(a, b), 0).
struct Rotation {
  double c = 1.0;
  double s = 0.0;
};

Rotation Zeroing(double a, double b) {
  const double h = std::hypot(a, b);
  if (h == 0.0) return {};
  return {a / h, b / h};
}

void RotateColumns(const Rotation& g, Eigen::Index i, Eigen::Index j, Eigen::MatrixXd* m) {
  const Eigen::VectorXd ci = m->col(i);
  m->col(i) = g.c * ci + g.s * m->col(j);
  m->col(j) = -g.s * ci + g.c * m->col(j);
}

// The method's factors. Invariants: H⁻¹ = J Jᵀ, and Jᵀ N = [R; 0] for the q active normals N
// (R upper triangular, q × q), so that J's columns q… span the directions along which the active
// constraints do not change.
class ActiveSet {
 public:
  explicit ActiveSet(const Eigen::MatrixXd& l_factor)
      : n_(l_factor.rows()),
        j_(l_factor.transpose().triangularView<Eigen::Upper>().solve(
            Eigen::MatrixXd::Identity(n_, n_))),
        r_(Eigen::MatrixXd::Zero(n_, n_)) {}

  int size() const { return q_; }
  const Eigen::MatrixXd& j() const { return j_; }

  // The primal step direction z (the change of x per unit of the new multiplier) and the
  // change r of the active multipliers, for the normal `normal` about to be added.
  void Directions(const Eigen::VectorXd& normal, Eigen::VectorXd* d, Eigen::VectorXd* z,
                  Eigen::VectorXd* r) const {
    *d = j_.transpose() * normal;
    *z = j_.rightCols(n_ - q_) * d->tail(n_ - q_);
    *r = r_.topLeftCorner(q_, q_).triangularView<Eigen::Upper>().solve(d->head(q_));
  }

  // Adds the normal whose d = Jᵀ n was just computed by Directions.
  void Add(Eigen::VectorXd d) {
    for (Eigen::Index k = n_ - 1; k > q_; --k) {
      const Rotation g = Zeroing(d[k - 1], d[k]);
      d[k - 1] = std::hypot(d[k - 1], d[k]);
      d[k] = 0.0;
      RotateColumns(g, k - 1, k, &j_);
    }
    r_.col(q_).head(q_ + 1) = d.head(q_ + 1);
    ++q_;
  }

  // Removes active constraint k (0-based position in the active set).
  void Drop(int k) {
    for (int c = k; c + 1 < q_; ++c) r_.col(c).head(c + 2) = r_.col(c + 1).head(c + 2);
    r_.col(q_ - 1).setZero();
    for (int c = k; c + 1 < q_; ++c) {
      const Rotation g = Zeroing(r_(c, c), r_(c + 1, c));
      const Eigen::RowVectorXd upper = r_.row(c);
      r_.row(c) = g.c * upper + g.s * r_.row(c + 1);
      r_.row(c + 1) = -g.s * upper + g.c * r_.row(c + 1);
      r_(c + 1, c) = 0.0;
      RotateColumns(g, c, c + 1, &j_);
    }
    --q_;
  }

 private:
  Eigen::Index n_;
  Eigen::MatrixXd j_;
  Eigen::MatrixXd r_;
  int q_ = 0;
};

}  // namespace

// One function for the whole dual iteration: its steps share the iterate, the multipliers and
// the factors, and splitting them would pass all of them around (the method's own description
// is one loop).
DenseQpSolution SolveDenseQp(const DenseQp& qp,  // NOLINT(readability-function-size)
                             double feasibility_tolerance) {
  DenseQpSolution out;
  const Eigen::Index n = qp.gradient.size();
  const Eigen::LLT<Eigen::MatrixXd> llt(qp.hessian);
  if (llt.info() != Eigen::Success) {
    out.status = DenseQpStatus::kNotConvex;
    return out;
  }
  const Inequalities c = OneSided(qp);
  const Eigen::Index p = c.bounds.size();
  ActiveSet active(llt.matrixL());
  Eigen::VectorXd x = -llt.solve(qp.gradient);  // the unconstrained minimum
  std::vector<int> members;                     // constraint index per active position
  std::vector<double> u;                        // multiplier per active position
  std::vector<char> is_active(static_cast<size_t>(p), 0);
  const int cap = static_cast<int>(10 * (n + p) + 50);

  for (int iteration = 0; iteration < cap; ++iteration) {
    // Step 1: the most violated constraint, by distance to its plane.
    int violated = -1;
    double worst = 0.0;
    for (Eigen::Index i = 0; i < p; ++i) {
      if (is_active[static_cast<size_t>(i)]) continue;
      const double s = c.normals.col(i).dot(x) - c.bounds[i];
      if (s >= -feasibility_tolerance * (1.0 + std::abs(c.bounds[i]))) continue;
      const double distance = s / c.normals.col(i).norm();
      if (distance < worst) {
        worst = distance;
        violated = static_cast<int>(i);
      }
    }
    if (violated < 0) {
      out.status = DenseQpStatus::kOptimal;
      out.x = std::move(x);
      return out;
    }
    const Eigen::VectorXd normal = c.normals.col(violated);
    double u_new = 0.0;
    // Step 2: move until the constraint is satisfied, dropping blocking ones on the way.
    for (; iteration < cap; ++iteration) {
      Eigen::VectorXd d, z, r;
      active.Directions(normal, &d, &z, &r);
      double t1 = kInf;
      int block = -1;
      for (int k = 0; k < active.size(); ++k) {
        if (r[k] > 0.0 && u[static_cast<size_t>(k)] / r[k] < t1) {
          t1 = u[static_cast<size_t>(k)] / r[k];
          block = k;
        }
      }
      const double zn = z.dot(normal);
      const double slack = normal.dot(x) - c.bounds[violated];
      const double t2 = zn > 1e-14 * d.squaredNorm() ? -slack / zn : kInf;
      if (!std::isfinite(t1) && !std::isfinite(t2)) {
        out.status = DenseQpStatus::kInfeasible;
        return out;
      }
      const double t = std::min(t1, t2);
      if (std::isfinite(t2)) x += t * z;
      for (int k = 0; k < active.size(); ++k) {
        u[static_cast<size_t>(k)] = std::max(0.0, u[static_cast<size_t>(k)] - t * r[k]);
      }
      u_new += t;
      ++out.active_set_changes;
      if (t2 <= t1) {
        active.Add(std::move(d));
        members.push_back(violated);
        u.push_back(u_new);
        is_active[static_cast<size_t>(violated)] = 1;
        break;
      }
      is_active[static_cast<size_t>(members[static_cast<size_t>(block)])] = 0;
      members.erase(members.begin() + block);
      u.erase(u.begin() + block);
      active.Drop(block);
    }
  }
  out.status = DenseQpStatus::kIterationLimit;
  return out;
}

}  // namespace fmpc::internal
