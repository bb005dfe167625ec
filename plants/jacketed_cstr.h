// MIMO jacketed CSTR, A → B, with feed flow and coolant flow as inputs (Morningred et al. 1990;
// Henson & Seborg; the paper's example 2 as PLANTS.md §2 fixes it). Time unit: minutes.
//
//   dC_A/dt = q/V·(C_Af − C_A) − k0·exp(−E/(R T))·C_A
//   dT/dt   = q/V·(T_f − T) + (−ΔH)·k0·exp(−E/(R T))·C_A/(ρ C_p)
//             + ρ_c C_pc/(ρ C_p V)·q_c·[1 − exp(−hA/(q_c ρ_c C_pc))]·(T_cf − T)
//
// States and outputs x = y = (C_A mol/L, T K); inputs u = (q ≡ W, q_c ≡ W_c) L/min;
// disturbances d = (C_Af mol/L, T_f K). Nominal q_c = 103.41 L/min gives C_A = 0.1000 mol/L,
// T = 438.54 K, open-loop stable (eigenvalues −1.34 ± 3.03i min⁻¹).
#ifndef FMPC_PLANTS_JACKETED_CSTR_H_
#define FMPC_PLANTS_JACKETED_CSTR_H_

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "plants/internal/tagged_plant.h"
#include "plants/plant.h"

namespace fmpc {

struct JacketedCstrParams {
  double volume = 100.0;           // V, L
  double k0 = 7.2e10;              // min⁻¹
  double e_over_r = 1.0e4;         // K
  double minus_dh = 2.0e5;         // −ΔH, cal/mol
  double rho = 1000.0;             // g/L
  double cp = 1.0;                 // cal/(g K)
  double rho_c = 1000.0;           // g/L
  double cp_c = 1.0;               // cal/(g K)
  double ha = 7.0e5;               // cal/(min K)
  double coolant_inlet_t = 350.0;  // T_cf, K
};

// xdot = f(x, u, d) for x = (C_A, T), u = (q, q_c), d = (C_Af, T_f).
template <typename T>
void JacketedCstrRhs(const JacketedCstrParams& p, const T* x, const T* u, const T* d, T* xdot) {
  using std::exp;
  const T& ca = x[0];
  const T& temp = x[1];
  const T& q = u[0];
  const T& qc = u[1];
  const T rate = p.k0 * exp(-p.e_over_r / temp) * ca;
  const T jacket = p.rho_c * p.cp_c / (p.rho * p.cp * p.volume) * qc *
                   (1.0 - exp(-p.ha / (qc * p.rho_c * p.cp_c))) * (p.coolant_inlet_t - temp);
  xdot[0] = q / p.volume * (d[0] - ca) - rate;
  xdot[1] = q / p.volume * (d[1] - temp) + p.minus_dh * rate / (p.rho * p.cp) + jacket;
}

class JacketedCstrModel final
    : public internal::TaggedPlant<JacketedCstrModel, JacketedCstrParams> {
 public:
  // "jacketed_cstr", in min. Nominal q = 100, q_c = 103.41 L/min; C_Af = 1 mol/L, T_f = 350 K;
  // q ∈ [80, 120], q_c ∈ [85, 115] L/min, ±2 L/min per sample (chosen, PLANTS.md §2);
  // Ts = 0.1 min.
  explicit JacketedCstrModel(const JacketedCstrParams& params = {});
  // The named constants of parameter(), SetParameter().
  static const internal::ParameterTable<JacketedCstrParams>& Parameters();

  absl::Status Rhs(const double* x, const double* u, const double* d,
                   double* xdot) const noexcept override;
  void Outputs(const double* x, const double* u, const double* d,
               double* y) const noexcept override;
  Eigen::VectorXd InitialGuess(const Eigen::VectorXd& u, const Eigen::VectorXd& d) const override;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_JACKETED_CSTR_H_
