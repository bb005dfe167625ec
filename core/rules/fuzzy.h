// Fuzzy rule membership and defuzzification (Peng & Jang 1996, eq. 8–9), written once and
// templated on the scalar T (double, or fmpc::Jet for exact gradients with respect to the query).
//
// For a query z and a rule with antecedent a (both scaled, dimensionless), per element i:
//   μ_i = trapezoid(|z_i − a_i|) = 1                          for |z_i − a_i| ≤ α_i
//                                = (α_i + β_i − |z_i − a_i|)/β_i  for α_i < |·| < α_i + β_i
//                                = 0                          beyond α_i + β_i
// (α_i: the measurement-noise half-width, the trapezoid's flat top; β_i: the rule's triangular
// half-width). The rule's membership combines the μ_i by a t-norm (see TNorm in model_spec.h):
// min (eq. 8, the paper's), product, or the smooth soft-min. Eq. 9 defuzzifies:
//   ŷ = Σ_j μ_j c_j / Σ_j μ_j
// over the rules j that fire (μ_j > 0). Every t-norm here is zero outside the box
// |z_i − a_i| < α_i + β_i, so an index returning the rules inside that box finds every rule that
// can fire.
//
// Derivatives: comparisons look at values only (jet.h), so at a trapezoid corner (|z_i − a_i| =
// α_i or α_i + β_i) or a tie under min the derivative is that of one adjacent piece; elsewhere it
// is exact. Rules whose membership is 0 contribute nothing, not even to the derivative.
//
// Thread-safety: pure functions.
#ifndef FMPC_CORE_RULES_FUZZY_H_
#define FMPC_CORE_RULES_FUZZY_H_

#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "core/autodiff/jet.h"
#include "core/rules/model_spec.h"

namespace fmpc {

// Effective per-element parameters of eq. 8 (all scaled units). alpha.size() == beta.size() ==
// the antecedent dimension.
struct FuzzyParams {
  std::vector<double> alpha;
  std::vector<double> beta;
  TNorm t_norm = TNorm::kMin;
  double softmin_sharpness = 20.0;

  int dim() const { return static_cast<int>(alpha.size()); }
  // Half-width of the support box in element i: α_i + β_i.
  double support(int i) const {
    return alpha[static_cast<size_t>(i)] + beta[static_cast<size_t>(i)];
  }
};

// μ_i of one element (see the file comment). β = 0 makes it a crisp open box of half-width α.
template <typename T>
T TrapezoidMembership(const T& z, double center, double alpha, double beta) {
  using std::abs;
  const T d = abs(z - center);
  // β = 0: the open box |z − a| < α, the same box the index searches.
  if (beta <= 0.0) return d < alpha ? T(1.0) : T(0.0);
  if (d <= alpha) return T(1.0);
  if (d >= alpha + beta) return T(0.0);
  return (T(alpha + beta) - d) / T(beta);
}

// μ_j of one rule with antecedent a (dim elements) for the query z (dim elements), eq. 8.
template <typename T>
T RuleMembership(const T* z, const double* a, const FuzzyParams& p) {
  const size_t udim = static_cast<size_t>(p.dim());
  // A value pass decides which elements matter (exactly as the value comparisons would on a
  // Jet): a zero anywhere ends the rule, elements on the flat top contribute a constant 1, and
  // under min only the smallest element carries a derivative. Scalar work on T is then spent on
  // the elements that shape μ_j alone.
  auto value_of = [&](size_t i) {
    return TrapezoidMembership(Value(z[i]), a[i], p.alpha[i], p.beta[i]);
  };
  auto element = [&](size_t i) { return TrapezoidMembership(z[i], a[i], p.alpha[i], p.beta[i]); };
  switch (p.t_norm) {
    case TNorm::kProduct: {
      for (size_t i = 0; i < udim; ++i) {
        if (value_of(i) <= 0.0) return T(0.0);
      }
      T mu(1.0);
      for (size_t i = 0; i < udim; ++i) {
        if (value_of(i) < 1.0) mu = mu * element(i);
      }
      return mu;
    }
    case TNorm::kSoftMin: {
      using std::exp;
      using std::log;
      // Power mean M_{−κ}(μ) = exp(−L/κ) with L = log((1/D) Σ exp(s_i)), s_i = −κ log μ_i ≥ 0,
      // evaluated with the largest s_i factored out so that nothing overflows.
      const double kappa = p.softmin_sharpness;
      double s_max = 0.0;
      size_t partial = 0;  // elements with μ_i < 1
      for (size_t i = 0; i < udim; ++i) {
        const double mi = value_of(i);
        if (mi <= 0.0) return T(0.0);
        if (mi < 1.0) {
          ++partial;
          s_max = std::max(s_max, -kappa * std::log(mi));
        }
      }
      if (partial == 0) return T(1.0);
      // Elements with μ_i = 1 have s_i = 0 and contribute exp(−s_max) each, with zero gradient.
      T sum(static_cast<double>(udim - partial) * std::exp(-s_max));
      for (size_t i = 0; i < udim; ++i) {
        if (value_of(i) < 1.0) sum = sum + exp(-kappa * log(element(i)) - s_max);
      }
      const T big_l = T(s_max) + log(sum / T(static_cast<double>(udim)));
      return exp(-big_l / T(kappa));
    }
    case TNorm::kMin:
    default: {
      double best = 1.0;
      size_t arg = udim;
      for (size_t i = 0; i < udim; ++i) {
        const double mi = value_of(i);
        if (mi <= 0.0) return T(0.0);
        if (mi < best) {
          best = mi;
          arg = i;
        }
      }
      if (arg == udim) return T(1.0);
      return element(arg);
    }
  }
}

// Eq. 9 over the candidate rules `candidates` (indices into row-major antecedents
// [size × dim] and consequents [size × ny]). Writes ŷ (ny elements) when at least one rule fires
// and returns Σ μ_j (0 when none fires, `y` then untouched). `fired` may be null.
// The sum runs in the order of `candidates`: give them sorted for reproducible bits.
template <typename T>
double DefuzzifyCandidates(const T* z, const double* antecedents, const double* consequents, int ny,
                           std::span<const uint32_t> candidates, const FuzzyParams& p, T* y,
                           int64_t* fired) {
  const size_t dim = static_cast<size_t>(p.dim());
  const size_t uny = static_cast<size_t>(ny);
  T den(0.0);
  std::vector<T> num(uny, T(0.0));
  int64_t count = 0;
  for (uint32_t j : candidates) {
    const T mu = RuleMembership(z, antecedents + dim * j, p);
    if (mu <= 0.0) continue;
    ++count;
    den = den + mu;
    const double* c = consequents + uny * j;
    for (size_t r = 0; r < uny; ++r) num[r] = num[r] + mu * c[r];
  }
  if (fired != nullptr) *fired = count;
  if (count == 0) return 0.0;
  for (size_t r = 0; r < uny; ++r) y[r] = num[r] / den;
  return Value(den);
}

}  // namespace fmpc

#endif  // FMPC_CORE_RULES_FUZZY_H_
