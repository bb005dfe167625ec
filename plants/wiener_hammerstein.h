// A Wiener–Hammerstein test plant (not the paper's): a level loop whose measurement saturates
// at the top of its range, the shape of many real level and flow signals. Time unit: seconds.
//
//   dz/dt = (OP − z)/τ_in                      valve and actuator (linear block 1)
//   w     = g · tanh(z/s) + d                   the valve's saturating characteristic plus the
//                                               unmeasured inflow d (static nonlinearity)
//   dh/dt = (w − h)/τ_out                       the vessel (linear block 2)
//   LI    = min(h, 10 V)                        the transmitter saturates at 10 V
//
// Input u = FV-301.OP (%), output y = LI-301 (V, range 0–10), disturbance d (V, nominal 0).
// Defaults: τ_in 20 s, g 10.5 V, s 55 %, τ_out 60 s, Ts 5 s: the steady-state gain falls from
// 0.19 V/% at OP 0 to 0.02 V/% at OP 100, and with d = 1 V the level pins at 10 V above OP ≈ 70 %.
#ifndef FMPC_PLANTS_WIENER_HAMMERSTEIN_H_
#define FMPC_PLANTS_WIENER_HAMMERSTEIN_H_

#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "plants/internal/tagged_plant.h"
#include "plants/plant.h"

namespace fmpc {

struct WienerHammersteinParams {
  double tau_in = 20.0;   // s
  double gain = 10.5;     // V
  double shape = 55.0;    // %
  double tau_out = 60.0;  // s
  double top = 10.0;      // V, where the transmitter saturates
};

class WienerHammersteinModel final
    : public internal::TaggedPlant<WienerHammersteinModel, WienerHammersteinParams> {
 public:
  // "wiener_hammerstein", in s. Nominal OP = 50 %, d = 0 V; OP ∈ [0, 100] %, full stroke in
  // one sample; Ts = 5 s.
  explicit WienerHammersteinModel(const WienerHammersteinParams& params = {});
  // The named constants of parameter(), SetParameter().
  static const internal::ParameterTable<WienerHammersteinParams>& Parameters();

  absl::Status Rhs(const double* x, const double* u, const double* d,
                   double* xdot) const noexcept override;
  void Outputs(const double* x, const double* u, const double* d,
               double* y) const noexcept override;
  Eigen::VectorXd InitialGuess(const Eigen::VectorXd& u, const Eigen::VectorXd& d) const override;

 private:
  double Characteristic(double z, double d) const;
};

}  // namespace fmpc

#endif  // FMPC_PLANTS_WIENER_HAMMERSTEIN_H_
