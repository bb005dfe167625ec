// Forward-mode dual numbers ("jets") for exact first derivatives.
//
// A Jet carries a value `a` and its gradient `v` with respect to a set of independent variables.
// The rule predictors and the NMPC objective are written once, templated on their scalar type,
// and run on `double` for values and on Jet for gradients (the idea of Ceres' jet.h; this is an
// independent implementation). An empty gradient (v.size() == 0) denotes a constant, so that
// constants built from doubles never allocate and mix freely with variables.
//
// Gradient storage: `Vec` is any Eigen column vector type. Use `Jet<>` (heap, any size) or
// `SmallJet` (no heap up to 64 variables: the NMPC decision vector of a control horizon).
//
// Thread-safety: value type, no shared state.
#ifndef FMPC_CORE_AUTODIFF_JET_H_
#define FMPC_CORE_AUTODIFF_JET_H_

#include <Eigen/Core>
#include <cmath>

namespace fmpc {

template <typename Vec = Eigen::VectorXd>
struct Jet {
  using Gradient = Vec;

  double a = 0.0;
  Vec v;  // empty for a constant

  Jet() = default;
  Jet(double value) : a(value) {}  // NOLINT(runtime/explicit): constants convert implicitly
  Jet(double value, Vec gradient) : a(value), v(std::move(gradient)) {}

  // The k-th of n independent variables, with value x.
  static Jet Variable(double x, int k, int n) {
    Jet j(x);
    j.v.setZero(n);
    j.v[k] = 1.0;
    return j;
  }

  bool is_constant() const { return v.size() == 0; }

  Jet& operator+=(const Jet& o) { return *this = *this + o; }
  Jet& operator-=(const Jet& o) { return *this = *this - o; }
  Jet& operator*=(const Jet& o) { return *this = *this * o; }
  Jet& operator/=(const Jet& o) { return *this = *this / o; }

  // Linear combination p*x.v + q*y.v, treating an empty gradient as zero.
  static Vec Combine(double p, const Vec& x, double q, const Vec& y) {
    if (x.size() == 0) return y.size() == 0 ? Vec() : Vec(q * y);
    if (y.size() == 0) return Vec(p * x);
    return Vec(p * x + q * y);
  }
  static Vec Scale(double p, const Vec& x) { return x.size() == 0 ? Vec() : Vec(p * x); }

  friend Jet operator+(const Jet& x, const Jet& y) {
    return Jet(x.a + y.a, Combine(1.0, x.v, 1.0, y.v));
  }
  friend Jet operator-(const Jet& x, const Jet& y) {
    return Jet(x.a - y.a, Combine(1.0, x.v, -1.0, y.v));
  }
  friend Jet operator-(const Jet& x) { return Jet(-x.a, Scale(-1.0, x.v)); }
  friend Jet operator+(const Jet& x) { return x; }
  friend Jet operator*(const Jet& x, const Jet& y) {
    return Jet(x.a * y.a, Combine(y.a, x.v, x.a, y.v));
  }
  friend Jet operator/(const Jet& x, const Jet& y) {
    const double inv = 1.0 / y.a;
    const double q = x.a * inv;
    return Jet(q, Combine(inv, x.v, -q * inv, y.v));
  }

  // Comparisons look at values only: branches (min, trapezoid corners) pick a piece, and the
  // derivative is that piece's derivative.
  friend bool operator<(const Jet& x, const Jet& y) { return x.a < y.a; }
  friend bool operator>(const Jet& x, const Jet& y) { return x.a > y.a; }
  friend bool operator<=(const Jet& x, const Jet& y) { return x.a <= y.a; }
  friend bool operator>=(const Jet& x, const Jet& y) { return x.a >= y.a; }
  friend bool operator==(const Jet& x, const Jet& y) { return x.a == y.a; }
  friend bool operator!=(const Jet& x, const Jet& y) { return x.a != y.a; }
};

// 64 independent variables without heap allocation.
using SmallJet = Jet<Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 64, 1>>;

// Value(x): the double inside any scalar the templated code runs on.
inline double Value(double x) { return x; }
template <typename V>
double Value(const Jet<V>& x) {
  return x.a;
}

// Elementary functions: chain rule f(a) + f'(a) v.
template <typename V>
Jet<V> abs(const Jet<V>& x) {
  return x.a < 0.0 ? -x : x;
}
template <typename V>
Jet<V> sqrt(const Jet<V>& x) {
  const double s = std::sqrt(x.a);
  return Jet<V>(s, Jet<V>::Scale(s > 0.0 ? 0.5 / s : 0.0, x.v));
}
template <typename V>
Jet<V> exp(const Jet<V>& x) {
  const double e = std::exp(x.a);
  return Jet<V>(e, Jet<V>::Scale(e, x.v));
}
template <typename V>
Jet<V> log(const Jet<V>& x) {
  return Jet<V>(std::log(x.a), Jet<V>::Scale(1.0 / x.a, x.v));
}
template <typename V>
Jet<V> tanh(const Jet<V>& x) {
  const double t = std::tanh(x.a);
  return Jet<V>(t, Jet<V>::Scale(1.0 - t * t, x.v));
}
template <typename V>
Jet<V> pow(const Jet<V>& x, double p) {
  const double xp = std::pow(x.a, p);
  return Jet<V>(xp, Jet<V>::Scale(x.a == 0.0 ? 0.0 : p * xp / x.a, x.v));
}
template <typename V>
Jet<V> fmin(const Jet<V>& x, const Jet<V>& y) {
  return y.a < x.a ? y : x;
}
template <typename V>
Jet<V> fmax(const Jet<V>& x, const Jet<V>& y) {
  return y.a > x.a ? y : x;
}
template <typename V>
bool isfinite(const Jet<V>& x) {
  return std::isfinite(x.a) && (x.v.size() == 0 || x.v.allFinite());
}

}  // namespace fmpc

#endif  // FMPC_CORE_AUTODIFF_JET_H_
