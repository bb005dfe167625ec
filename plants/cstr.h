// SISO CSTR with the reversible exothermic reaction A ⇌ R (Economou, Morari & Palsson 1986;
// the paper's example 1; PLANTS.md §1). Time unit: seconds.
//
//   dA/dt = (A_i − A)/τ − k1·A + k−1·R
//   dR/dt = (R_i − R)/τ + k1·A − k−1·R
//   dT/dt = (T_i − T)/τ + (−ΔH)/(ρC_p)·(k1·A − k−1·R)
//   k1 = C1·exp(−Q1/(R_g·T)),  k−1 = C−1·exp(−Q−1/(R_g·T))
//
// States x = (A, R) mol/L and T in K; input u = T_i (K); output y = R (the paper's R_o);
// disturbance d = A_i (mol/L, unmeasured). The steady-state gain dR/dT_i changes sign near
// T_i ≈ 436 K (input multiplicity).
//
// CstrRhs is templated on the scalar so that a physical-model predictor can run it on
// fmpc::Jet for exact derivatives; CstrModel runs it on double.
#ifndef FMPC_PLANTS_CSTR_H_
#define FMPC_PLANTS_CSTR_H_

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "plants/internal/parameter_table.h"
#include "plants/internal/tagged_plant.h"
#include "plants/plant.h"

namespace fmpc {

struct CstrParams {
  double c1 = 5.0e3;        // s⁻¹
  double c_minus1 = 1.0e6;  // s⁻¹
  double q1 = 1.0e4;        // cal/mol
  double q_minus1 = 1.5e4;  // cal/mol
  double r_gas = 1.987;     // cal/(mol K)
  double heat_rise = 5.0;   // (−ΔH)/(ρ C_p), K·L/mol
  double tau = 60.0;        // residence time, s
  double r_inlet = 0.0;     // R_i, mol/L
};

// xdot = f(x, u, d) for x = (A, R, T), u = (T_i), d = (A_i).
template <typename T>
void CstrRhs(const CstrParams& p, const T* x, const T* u, const T* d, T* xdot) {
  using std::exp;
  const T& a = x[0];
  const T& r = x[1];
  const T& temp = x[2];
  const T k1 = p.c1 * exp(-p.q1 / (p.r_gas * temp));
  const T km1 = p.c_minus1 * exp(-p.q_minus1 / (p.r_gas * temp));
  const T rate = k1 * a - km1 * r;
  xdot[0] = (d[0] - a) / p.tau - rate;
  xdot[1] = (p.r_inlet - r) / p.tau + rate;
  xdot[2] = (u[0] - temp) / p.tau + p.heat_rise * rate;
}

class CstrModel final : public internal::TaggedPlant<CstrModel, CstrParams> {
 public:
  // "cstr", in s. Nominal T_i = 427 K, A_i = 1.0 mol/L; T_i ∈ [400, 450] K, |ΔT_i| ≤ 5 K per
  // sample (chosen, PLANTS.md §1); Ts = 15 s.
  explicit CstrModel(const CstrParams& params = {});
  // The named constants of parameter(), SetParameter().
  static const internal::ParameterTable<CstrParams>& Parameters();

  absl::Status Rhs(const double* x, const double* u, const double* d,
                   double* xdot) const noexcept override;
  void Outputs(const double* x, const double* u, const double* d,
               double* y) const noexcept override;
  Eigen::VectorXd InitialGuess(const Eigen::VectorXd& u, const Eigen::VectorXd& d) const override;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_CSTR_H_
